#!/usr/bin/env python3
"""Fast DDS's publication mode for the monitor: synchronous (the default) against asynchronous.

    source install/setup.bash && python bench/experiments/publication_mode.py [--rounds 2]

The profile of the running monitor (bench/profile_monitor.py) has rclpy's publish of the status
at about half of its VehicleState callback, most of it Fast DDS writing synchronously over
shared memory in the callback's thread. ``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS`` hands the
write to a Fast DDS thread instead. This runs bench/nodes.py's latency runs at 1 kHz
(VehicleState, then the odometry+imu input layer) against the installed monitor, the two modes
alternating round by round on 6,000 samples each, and writes
bench/results/nodes_publication_mode.json. Nothing in vehstab sets the mode: it is the
environment of the monitor's process.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import secrets
import sys
from pathlib import Path

import rclpy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nodes as B  # noqa: E402  (bench/nodes.py)

MODES = {"synchronous": {}, "asynchronous": {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--messages", type=int, default=6000)
    ap.add_argument("--out", type=Path,
                    default=B.REPO / "bench/results/nodes_publication_mode.json")
    args = ap.parse_args(argv)
    B.isolated_domain()
    params = B.load_preset(B.REPO / "config/vehicle.yaml").model
    states = B.bench_states(params, args.messages)
    context, node, executor = B.bench_node("mode")
    results: dict = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                     "load_average_before": list(os.getloadavg()), "rate_hz": 1000.0,
                     "messages": args.messages, "runs": []}
    try:
        for car in (False, True):
            for i in range(args.rounds):
                for mode, env in MODES.items():
                    monitor = B.Monitor(f"/mode{secrets.token_hex(3)}", 1000, car, env)
                    streams, key = B.car_streams(monitor, states, 1000.0, params) if car \
                        else B.vehicle_state_streams(monitor, states)
                    run = B.latency_run(node, executor, monitor, streams, 1000.0, 1000, key)
                    run["exit_code"] = monitor.stop()
                    run.pop("latencies_ms")
                    run.update(path="odometry+imu" if car else "VehicleState", mode=mode,
                               round=i + 1)
                    results["runs"].append(run)
                    print(f"{run['path']} {mode} round {i + 1}: p50 {run['p50_ms']:.2f} p90 "
                          f"{run['p90_ms']:.2f} p99 {run['p99_ms']:.2f} ms, callback p50 "
                          f"{run['callback_us_p50']} us", flush=True)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    results["load_average_after"] = list(os.getloadavg())
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
