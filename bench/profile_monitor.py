#!/usr/bin/env python3
"""Where the running monitor's time goes: py-spy on the installed monitor during a latency run.

    source install/setup.bash && python bench/profile_monitor.py --py-spy PATH [--rate HZ]
        [--car] [--out bench/results/nodes_monitor_profile.json]

bench/nodes.py times the monitor's callback in a loop inside one process and, through the
monitor's diagnostics, inside the running node (``callback_us_p50``); the second is two to five
times the first. This bench says where that time goes in the running node: it starts the
installed monitor, feeds it one of bench/nodes.py's latency runs and samples it with py-spy
(https://github.com/benfred/py-spy, a sampling profiler that attaches to a running process; not
a dependency of vehstab: give the path of its executable, e.g. from ``pip download py-spy``).

Two passes, each on a fresh monitor:

* ``python``: Python frames only, sampled without pausing the monitor (``--nonblocking``), so
  the run's latencies stay what they are; the shares of the state (or trigger) callback's
  samples spent in each part: rclpy's publish, the assessment, the message conversions, the
  rest.
* ``native``: with the C and C++ frames (``--native``, which must pause the process for each
  sample, so this pass's latencies are distorted and not reported); the shares of the samples
  inside rclpy's publish spent in Fast DDS's write, in the conversion of the Python message to
  its C struct and in serialisation.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import secrets
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import rclpy

sys.path.insert(0, str(Path(__file__).resolve().parent))
import nodes as B  # noqa: E402  (bench/nodes.py: the monitor, the streams, the latency run)

PARTS = {  # share of the callback's samples whose stack contains the frame
    "publish (rclpy Publisher.publish)": "Publisher.publish",
    "assessment (StabilityMonitor.update)": "StabilityMonitor.update",
    "status message filled (status_to_msg)": "status_to_msg",
    "input message read (state_from_msg / InputLayer.on_message)": ("state_from_msg",
                                                                    "InputLayer.on_message"),
}
NATIVE_PARTS = {  # share of publish's samples
    "Fast DDS write (DataWriterImpl::write_w_timestamp)": "DataWriterImpl::write_w_timestamp",
    "of it: shared-memory transport send": "SharedMemTransport::send",
    "Python message to C struct (*__convert_from_py)": "__convert_from_py",
    "serialisation (TypeSupport::serialize)": "TypeSupport::serialize",
}


def _stacks(path: Path):
    for line in path.read_text().splitlines():
        if " " in line:
            stack, n = line.rsplit(" ", 1)
            yield [f.split(" (")[0] for f in stack.split(";") if f], int(n)


def _contains(frames: list[str], needle) -> bool:
    needles = (needle,) if isinstance(needle, str) else needle
    return any(n in f for f in frames for n in needles)


def shares(path: Path, anchor: tuple[str, ...], parts: dict) -> dict:
    """Samples whose stack contains ``anchor`` and, of them, the share containing each part."""
    inside = [(frames, n) for frames, n in _stacks(path) if _contains(frames, anchor)]
    total = sum(n for _, n in inside)
    frames = Counter()
    for f, n in inside:
        frames.update({name: n for name in set(f)})
    return {"samples": total,
            "shares": {name: (sum(n for f, n in inside if _contains(f, needle)) / total
                              if total else None) for name, needle in parts.items()},
            "top_frames": {name: n / total for name, n in frames.most_common(25)}}


def profiled_run(node, executor, params, states, rate: float, car: bool, spy: list[str],
                 out: Path) -> dict:
    """One latency run against a fresh installed monitor, sampled by ``spy`` into ``out``."""
    monitor = B.Monitor(f"/prof{secrets.token_hex(3)}", B.queue_depth(rate), car)
    streams, key = B.car_streams(monitor, states, rate, params) if car \
        else B.vehicle_state_streams(monitor, states)
    time.sleep(8.0)  # the monitor's start-up (region, basin shapes), not to be sampled
    duration = int(len(states) / rate) + 2
    proc = subprocess.Popen([*spy, "-f", "raw", "-o", str(out), "-p", str(monitor.proc.pid),
                             "-d", str(duration)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    run = B.latency_run(node, executor, monitor, streams, rate, B.queue_depth(rate), key)
    err = proc.communicate(timeout=duration + 60)[1]
    monitor.stop()
    if proc.returncode != 0 or not out.exists():
        raise SystemExit(f"py-spy failed ({proc.returncode}): {err.strip()[-400:]}")
    run.pop("latencies_ms")
    return run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--py-spy", required=True, type=Path, help="the py-spy executable")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--car", action="store_true",
                    help="the input layer on Odometry + Imu instead of VehicleState")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each run [s]")
    ap.add_argument("--out", type=Path,
                    default=B.REPO / "bench/results/nodes_monitor_profile.json")
    args = ap.parse_args(argv)
    B.isolated_domain()
    params = B.load_preset(B.REPO / "config/vehicle.yaml").model
    states = B.bench_states(params, int(args.rate * args.seconds))
    context, node, executor = B.bench_node("prof")
    # the car path: both input callbacks (Odometry and the Imu trigger), as input_cost_us
    anchor = ("InputSubscriptions._callback",) if args.car else ("MonitorNode._on_state",)
    results: dict = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                     "load_average_before": list(os.getloadavg()), "rate_hz": args.rate,
                     "path": "odometry+imu" if args.car else "VehicleState",
                     "py_spy": subprocess.run([str(args.py_spy), "--version"], text=True,
                                              capture_output=True).stdout.strip()}
    tmp = Path(f"/tmp/vehstab_profile_{secrets.token_hex(3)}")
    try:
        spy = [str(args.py_spy), "record", "--nonblocking", "-r", "500"]
        run = profiled_run(node, executor, params, states, args.rate, args.car, spy,
                           tmp.with_suffix(".python.txt"))
        results["python"] = {"latency_run": run, **shares(tmp.with_suffix(".python.txt"),
                                                          anchor, PARTS)}
        spy = [str(args.py_spy), "record", "--native", "-r", "200"]
        profiled_run(node, executor, params, states, args.rate, args.car, spy,
                     tmp.with_suffix(".native.txt"))
        results["native"] = shares(tmp.with_suffix(".native.txt"), ("Publisher.publish",),
                                   NATIVE_PARTS)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for suffix in (".python.txt", ".native.txt"):
            tmp.with_suffix(suffix).unlink(missing_ok=True)
    results["load_average_after"] = list(os.getloadavg())
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
