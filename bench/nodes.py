#!/usr/bin/env python3
"""Bench of the ROS 2 nodes: writes bench/results/nodes.json (nothing asserts on it).

    source install/setup.bash && python bench/nodes.py [--messages N] [--out PATH]

Figures (issue 5, "Numbers"):

* ``latency_p50_ms_100hz`` / ``latency_p99_ms_100hz`` and the same at 1 kHz: end-to-end latency
  from the publication of a VehicleState to the reception of its StabilityStatus (matched by
  ``source_sequence``), both instants taken in this process on the monotonic clock. The monitor
  is the installed executable (``install/vehstab_ros/lib/vehstab_ros/monitor``, what ``ros2
  run`` execs) in its own process; this process publishes from a paced loop (reliable, the
  control-loop QoS) and receives on a second thread. ``--messages`` (default 10,000) per rate.
* ``latency_p50_ms_odometry_imu_1khz`` / ``latency_p99_ms_odometry_imu_1khz``: the same through
  the input layer (``monitor.inputs.profile:=odometry+imu``) on what a car publishes
  (``vehstab_core.sim.CarSensors`` of the same samples): nav_msgs/Odometry and sensor_msgs/Imu
  at 1 kHz, the steering and the friction (std_msgs/Float64; friction known, as the
  VehicleState runs give it) at 100 Hz, the IMU published last (the profile's
  trigger); latency from the IMU's publication to the status with its stamp. Run between the
  VehicleState runs, in the same process, so that the two are on the same machine state.
  ``--latency-only`` runs the latency runs alone.
* ``latency_p50_ms_<run>_floor`` / ``latency_p99_ms_<run>_floor`` for each run above: the same
  samples through ``bench/_floor_node.py``, a node that answers every trigger at once without
  assessing (the same runner, executor and QoS as the monitor): the floor that DDS, the
  executor and this machine set. ``--rounds`` (default 2) rounds per run, each a fresh floor
  node and then a fresh monitor on their share of the samples, so that both see the same machine
  state; each kind's figures pool its rounds, and the rounds are in ``latency_runs``.
  ``latency_added_p50_ms_<run>``: the monitor's median above the floor's. Every run starts
  once its target has answered the warm-up and gone quiet: a node can match before it spins.
* ``input_cost_us`` next to ``monitor_cost_us``: the monitor's per-message cost in process, on
  the same samples, through the input layer (per trigger: the Odometry and the Imu callbacks)
  and through VehicleState (its state callback), with ``input_to_state_cost_ratio`` and a
  cProfile breakdown of each (``input_profile``, ``monitor_profile``): what the Python side of
  each path costs, apart from DDS and the executor. ``--cost-only`` runs these alone (seconds).
* ``dropped``: states published without a status received (all rates), by sequence number.
* ``monitor_cost_us``: the monitor node's per-message cost in process (its state callback:
  message to dataclass, StabilityMonitor.update, status message, publish), median over the same
  states; ``naive_cost_us``: a naive monitor that solves everything per message from scratch
  (find_equilibria for the equilibria and eigenvalues, bifurcation_diagram in steering and in
  speed for the critical values and margins), median over ``--naive-messages`` states, run as a
  node fed over DDS at a rate it sustains (half its measured throughput); ``cost_ratio``.
* ``simulator_rtf``: simulated seconds per wall second of the installed simulator free-running
  (``simulator.real_time_factor:=0``) at 100 Hz, from the stamps of the states received;
  ``simulator_rtf_1khz`` likewise at 1 kHz; ``simulator_rtf_core``: VehicleSimulator.step alone.

The machine is shared: the load average before and after and the CPU count go into the JSON.
The bench's own process spins what every vehstab process spins (``vehstab_ros.executors``:
the EventsExecutor where rclpy has it); ``executor`` in the JSON says which.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import secrets
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.parameter import Parameter
from ament_index_python.packages import get_package_prefix
from rclpy.node import Node

from vehstab_core.analysis.branches import bifurcation_diagram, stable_segments
from vehstab_core.analysis.equilibria import find_equilibria
from vehstab_core.sim.manoeuvres import SineWithDwell, critical_steering_angle
from vehstab_core.model.params import load_preset
from vehstab_core.sim.simulation import VehicleSimulator
from vehstab_core.sim.car_sensors import CarSensors
from vehstab_msgs.msg import StabilityStatus, VehicleState
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from diagnostic_msgs.msg import DiagnosticArray
from vehstab_ros.car_topics import CarFrames, imu_msg, odometry_msg
from vehstab_ros.executors import default_kind, make_executor
from vehstab_ros.messages import state_to_msg
from vehstab_ros.monitor import MonitorNode
from vehstab_ros.qos import control_loop_qos
from vehstab_ros.runner import freeze_startup_objects

REPO = Path(__file__).resolve().parents[1]
LIB = Path(get_package_prefix("vehstab_ros")) / "lib/vehstab_ros"


def bench_states(params, n: int) -> list:
    """n realistic samples: repeated sines with dwell at 0.8 x the critical angle, 20 m/s."""
    crit = critical_steering_angle(params, 20.0)
    sim = VehicleSimulator(params)
    out = []
    k = 0
    while len(out) < n:
        sine = SineWithDwell(speed=20.0, amplitude=(0.8 if k % 2 == 0 else -0.8) * crit,
                             start_time=sim.time + 0.5)
        for _ in range(int((float(sine.end_time) - sim.time + 1.0) / sim.options.step)):
            out.append(sim.step(sine))
        k += 1
    return out[:n]


def percentile(values, q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if len(values) else math.nan


def ns_topics(ns: str) -> dict[str, str]:
    """The monitor's topics in namespace ``ns`` (vehstab/state -> <ns>/vehstab/state) and the
    car topics of the odometry+imu runs."""
    return {"state": f"{ns}/vehstab/state", "stability": f"{ns}/vehstab/stability",
            "odom": f"{ns}/odom", "imu": f"{ns}/imu",
            "steering_angle": f"{ns}/steering_angle", "friction": f"{ns}/friction"}


class Monitor:
    """The installed monitor executable on topics of its own; ``env``: variables added to its
    environment."""

    rear_axle = load_preset(REPO / "config/vehicle.yaml").model.vehicle.rear_axle_distance

    def __init__(self, ns: str, depth: int = 100, car_topics: bool = False,
                 env: dict[str, str] | None = None) -> None:
        self.topics = {**ns_topics(ns), "diagnostics": f"{ns}/diagnostics"}
        # car_topics: the input layer, profile odometry+imu, on this run's topics
        inputs = ["-p", "inputs.profile:=odometry+imu",
                  "-p", f"inputs.cg_offset_x:={self.rear_axle:.17g}",
                  *[a for q, topic in (("longitudinal_speed", "odom"), ("lateral_velocity", "odom"),
                                       ("yaw_rate", "imu"), ("lateral_acceleration", "imu"),
                                       ("longitudinal_acceleration", "imu"),
                                       ("steering_angle", "steering_angle"))
                    for a in ("-p", f"inputs.{q}.topic:={self.topics[topic]}")],
                  # the friction as known as in the VehicleState runs (else 10 assessments each)
                  "-p", f"inputs.friction.topic:={self.topics['friction']}",
                  "-p", "inputs.friction.type:=std_msgs/msg/Float64",
                  "-p", "inputs.friction.field:=data"] if car_topics else []
        self.proc = subprocess.Popen(
            [str(LIB / "monitor"), "--ros-args", *inputs,
             "-r", f"__ns:={ns}", "-r", f"/diagnostics:={ns}/diagnostics",
             "-p", f"state_depth:={depth}", "-p", f"qos.depth:={depth}",
             "-p", "stale_timeout:=3600.0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=None if env is None else {**os.environ, **env})

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        return self.proc.wait(timeout=30)


def isolated_domain() -> None:
    """This host only, on a domain of its own (``VEHSTAB_BENCH_DOMAIN``, else a random one in
    120-200), so that a bench never sees another run's nodes."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ["ROS_DOMAIN_ID"] = os.environ.get("VEHSTAB_BENCH_DOMAIN",
                                                 str(secrets.SystemRandom().randint(120, 200)))


def bench_node(prefix: str) -> tuple[Any, Node, Any]:
    """(context, node, executor) of a bench process, spun as every vehstab process is, with
    its start-up objects frozen (runner.py)."""
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node(f"{prefix}_{secrets.token_hex(3)}", context=context)
    executor = make_executor(context)
    executor.add_node(node)
    freeze_startup_objects()
    return context, node, executor


class Floor(Monitor):
    """bench/_floor_node.py on the monitor's topics: the same transport, no assessment."""

    def __init__(self, ns: str, depth: int = 100, car_topics: bool = False) -> None:
        self.topics = ns_topics(ns)  # no diagnostics: it does not time itself
        self.proc = subprocess.Popen(
            [sys.executable, str(REPO / "bench/_floor_node.py"), str(depth),
             "--ros-args", "-r", f"__ns:={ns}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def queue_depth(rate: float) -> int:
    """KEEP_LAST depth holding 1 s of messages at ``rate`` [Hz] (at least 100): what
    docs/nodes.md recommends, so that a stall of the shared machine up to 1 s loses nothing."""
    return max(100, int(round(rate)))


@dataclass
class Stream:
    """One topic of a latency run: message k of ``messages`` (None: none at k) after warm-up."""

    msg_type: Any
    topic: str
    messages: list
    warm: list


def _summary(lat: list[float]) -> dict:
    """Percentiles, maximum and count over 2 ms of latencies [ms]."""
    return {"p50_ms": percentile(lat, 50), "p90_ms": percentile(lat, 90),
            "p99_ms": percentile(lat, 99), "max_ms": max(lat) if lat else math.nan,
            "over_2ms": sum(1 for x in lat if x > 2.0)}


def latency_run(node: Node, executor, monitor: Monitor, streams: list[Stream], rate: float,
                depth: int, status_key: Callable[[StabilityStatus], int | None]) -> dict:
    """Publish the streams' messages at ``rate``, the last stream last (the trigger); match the
    statuses to k by ``status_key``; latency from the trigger's publication to its status."""
    published: dict[int, int] = {}
    received: dict[int, int] = {}
    answers = [0]  # every status, warm-up ones included

    def on_status(msg: StabilityStatus) -> None:
        answers[0] += 1
        k = status_key(msg)
        if k is not None:
            received.setdefault(k, time.monotonic_ns())

    sub = node.create_subscription(StabilityStatus, monitor.topics["stability"], on_status,
                                   control_loop_qos("reliable", max(1000, depth)))
    callback_us: dict[str, float] = {}  # the monitor's own timing of its callbacks, in situ

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {v.key: v.value for v in status.values}
            if "callback_us_p50" in values:
                callback_us.update(stamp=time.monotonic(),
                                   p50=float(values["callback_us_p50"]),
                                   p99=float(values["callback_us_p99"]))

    diag = (node.create_subscription(DiagnosticArray, monitor.topics["diagnostics"],
                                     on_diagnostics, 10)
            if "diagnostics" in monitor.topics else None)
    pubs = [node.create_publisher(s.msg_type, s.topic, control_loop_qos("reliable", depth))
            for s in streams]
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                               for _ in iter(stop.is_set, True)], daemon=True)
    spinner.start()
    deadline = time.monotonic() + 60
    while (min(pub.get_subscription_count() for pub in pubs) < 1
           or sub.get_publisher_count() < 1) and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting for discovery, checked on every pass
    # the monitor subscribes once it has seen the publisher (adaptive QoS): warm up with a few
    for k in range(max(len(s.warm) for s in streams)):
        for pub, stream in zip(pubs, streams):
            if k < len(stream.warm):
                pub.publish(stream.warm[k])
        time.sleep(0.01)
    _wait_until_drained(answers, time.monotonic() + 60)
    period_ns = int(1e9 / rate)
    n = len(streams[-1].messages)
    t0 = time.monotonic_ns() + 100_000_000
    for k in range(n):
        target = t0 + k * period_ns
        now = time.monotonic_ns()
        if target > now:  # sleep, never spin: the monitor needs the other core
            time.sleep((target - now) * 1e-9)
        for pub, stream in zip(pubs[:-1], streams[:-1]):
            if stream.messages[k] is not None:
                pub.publish(stream.messages[k])
        published[k] = time.monotonic_ns()
        pubs[-1].publish(streams[-1].messages[k])
    wait_until = time.monotonic() + 10
    while len([k for k in published if k in received]) < len(published) \
            and time.monotonic() < wait_until:
        time.sleep(0.05)
    ended = time.monotonic()
    while diag is not None and callback_us.get("stamp", 0.0) < ended \
            and time.monotonic() < ended + 5:
        time.sleep(0.05)  # a diagnostics message from after the last trigger
    stop.set()
    spinner.join()
    node.destroy_subscription(sub)
    if diag is not None:
        node.destroy_subscription(diag)
    for pub in pubs:
        node.destroy_publisher(pub)
    lat = [(received[k] - published[k]) * 1e-6 for k in published if k in received]
    achieved = (len(published) - 1) / ((published[len(published) - 1] - published[0]) * 1e-9)
    return {"latencies_ms": lat, "messages": len(published), "received": len(lat),
            "dropped": len(published) - len(lat),
            "dropped_sequences": [k for k in published if k not in received][:100],
            "rate_hz": rate, "queue_depth": depth, "topics": len(streams),
            "achieved_rate_hz": achieved, **_summary(lat),
            # over the monitor's last 1000 triggers (its diagnostics); None for the floor
            "callback_us_p50": callback_us.get("p50"), "callback_us_p99": callback_us.get("p99")}


def _wait_until_drained(answers: list[int], deadline: float, quiet_s: float = 0.3) -> None:
    """Until the target answered the warm-up and then went ``quiet_s`` without an answer.

    Matching says only that its subscriptions exist: a process may match while it is still
    starting (a floor node started just after a monitor exited matched about 2 s before it
    spun, and every latency of its run carried that backlog)."""
    last, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        if answers[0] != last:
            last, since = answers[0], time.monotonic()
        elif last > 0 and time.monotonic() - since >= quiet_s:
            return
        time.sleep(0.02)


def vehicle_state_streams(monitor: Monitor, states: list) -> tuple[list[Stream], Callable]:
    """VehicleState on one topic; statuses matched by source_sequence."""
    warm = [state_to_msg(s, 10**9 + k, "base_link", True) for k, s in enumerate(states[:50])]
    msgs = [state_to_msg(s, k, "base_link", True) for k, s in enumerate(states)]
    key = lambda m: None if m.level == StabilityStatus.STALE else m.source_sequence  # noqa: E731
    return [Stream(VehicleState, monitor.topics["state"], msgs, warm)], key


_T0 = 1000.0
"""Stamp of the first car message of a run [s] (warm-up messages are stamped before it)."""


def car_streams(monitor: Monitor, states: list, rate: float, params
                ) -> tuple[list[Stream], Callable]:
    """What a car publishes (simulator.outputs car): steering and the friction (known, as in the
    VehicleState runs) at a tenth of the rate, Odometry
    and Imu at ``rate``, the IMU last (the odometry+imu profile's trigger); statuses matched by
    source_stamp (the IMU's header stamp)."""
    sensors = CarSensors(params)
    signals = [replace(sensors.truth(s), time=_T0 + k / rate) for k, s in enumerate(states)]
    frames = CarFrames()
    warm = [replace(c, time=_T0 - 1.0 + k / rate) for k, c in enumerate(signals[:50])]

    def build(cs):
        return ([Float64(data=c.steering_angle) for c in cs],
                [odometry_msg(c, frames) for c in cs], [imu_msg(c, frames) for c in cs])

    (steer, odom, imu), (w_steer, w_odom, w_imu) = build(signals), build(warm)
    steer = [m if k % 10 == 0 else None for k, m in enumerate(steer)]
    mu = [Float64(data=s.mu) if k % 10 == 0 else None for k, s in enumerate(states)]
    w_mu = [Float64(data=s.mu) for s in states[:50]]
    t = monitor.topics
    streams = [Stream(Float64, t["friction"], mu, w_mu),
               Stream(Float64, t["steering_angle"], steer, w_steer),
               Stream(Odometry, t["odom"], odom, w_odom), Stream(Imu, t["imu"], imu, w_imu)]

    def key(m: StabilityStatus) -> int | None:
        if m.level == StabilityStatus.STALE:
            return None
        k = round((m.source_stamp.sec + 1e-9 * m.source_stamp.nanosec - _T0) * rate)
        return k if k >= 0 else None
    return streams, key


def naive_assess(params, delta: float, speed: float, beta: float, r: float, mu: float) -> dict:
    """Everything from scratch: equilibria, eigenvalues, critical angles and speeds, margins."""
    eq = find_equilibria(params, delta, speed, mu)
    stable = eq.stable
    if not stable:
        return {"level": "UNSTABLE"}
    near = min(stable, key=lambda e: math.hypot(e.sideslip_angle - beta, e.yaw_rate - r))
    out = {"eigenvalues": [complex(z) for z in near.eigenvalues]}
    dd = bifurcation_diagram(params, "steering_angle", longitudinal_speed=speed, mu=mu,
                             parameter_range=(-0.3, 0.3), start=delta)
    for seg in stable_segments(dd):
        if seg.low <= delta <= seg.high:
            out["critical_steering_angle_left"] = seg.high if int(seg.type_high) else math.inf
            out["critical_steering_angle_right"] = seg.low if int(seg.type_low) else -math.inf
    dv = bifurcation_diagram(params, "longitudinal_speed", steering_angle=delta, mu=mu,
                             parameter_range=(5.0, 50.0), start=min(max(speed, 5.0), 50.0))
    for seg in stable_segments(dv):
        if seg.low <= speed <= seg.high:
            out["critical_speed_lower"] = seg.low if int(seg.type_low) else -math.inf
            out["critical_speed_upper"] = seg.high if int(seg.type_high) else math.inf
    left = out.get("critical_steering_angle_left", math.nan)
    right = out.get("critical_steering_angle_right", math.nan)
    out["steering_margin"] = min(delta - right, left - delta)
    return out


class NaiveMonitorNode(Node):
    """A monitor that solves per message; records its per-message cost."""

    def __init__(self, context, params, topic: str) -> None:
        super().__init__("naive_monitor", context=context)
        self.params = params
        self.costs_us: list[float] = []
        self.create_subscription(VehicleState, topic, self._on_state,
                                 control_loop_qos("reliable", 100))

    def _on_state(self, msg: VehicleState) -> None:
        t = time.perf_counter()
        naive_assess(self.params, msg.steering_angle, msg.longitudinal_speed, msg.sideslip_angle,
                     msg.yaw_rate, msg.friction_coefficient)
        self.costs_us.append(1e6 * (time.perf_counter() - t))


class _Done(Exception):
    """--cost-only: the figures are in."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=10_000, help="states per rate (>= 10,000)")
    ap.add_argument("--naive-messages", type=int, default=40)
    ap.add_argument("--rtf-duration", type=float, default=60.0,
                    help="simulated seconds of the free-running simulator runs")
    ap.add_argument("--out", type=Path, default=REPO / "bench/results/nodes.json")
    ap.add_argument("--rounds", type=int, default=2,
                    help="rounds of floor node + monitor per latency run (the samples split)")
    ap.add_argument("--latency-only", action="store_true",
                    help="only the latency runs (VehicleState and the car topics side by side)")
    ap.add_argument("--cost-only", action="store_true",
                    help="only the in-process per-message costs of the VehicleState and the "
                         "input-layer paths, side by side (seconds)")
    args = ap.parse_args(argv)
    isolated_domain()
    load_before = os.getloadavg()
    started = time.monotonic()
    preset = load_preset(REPO / "config/vehicle.yaml")
    params = preset.model
    states = bench_states(params, args.messages)
    results: dict = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                     "cpu_count": os.cpu_count(), "load_average_before": list(load_before),
                     "python": sys.version.split()[0], "rmw": "rmw_fastrtps_cpp",
                     "qos": "KEEP_LAST 1 s of messages (100 at 100 Hz, 1000 at 1 kHz), RELIABLE, "
                            "VOLATILE (state and status)",
                     "executor": default_kind()}

    context, node, executor = bench_node("bench")
    try:
        if args.cost_only:
            path_cost_figures(context, params, states, results)
            raise _Done
        latency_figures(node, executor, params, states, args.rounds, results)
        if not args.latency_only:
            cost_figures(context, node, executor, params, states, args, results)
    except _Done:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    if not (args.latency_only or args.cost_only):
        rtf_figures(params, args, results)
    results["load_average_after"] = list(os.getloadavg())
    results["bench_seconds"] = time.monotonic() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps({k: v for k, v in results.items() if not isinstance(v, dict)}, indent=2))
    print(f"wrote {args.out}")
    return 0


LATENCY_RUNS = ((1000.0, "1khz"), (1000.0, "odometry_imu_1khz"), (100.0, "100hz"))
"""(rate [Hz], key suffix) of the latency runs: VehicleState at 1 kHz, the input layer
(Odometry + Imu) at 1 kHz, VehicleState at 100 Hz."""


def latency_figures(node: Node, executor, params, states: list, rounds: int, results: dict
                    ) -> None:
    """The latency runs into ``results``: for each of LATENCY_RUNS, ``rounds`` rounds, each a
    fresh floor node then a fresh monitor on 1/rounds of the samples, so that the two see the
    same machine state; the figures pool each kind's rounds (``..._floor`` for the floor)."""
    runs: dict = {}
    chunks = np.array_split(np.arange(len(states)), rounds)
    for rate, label in LATENCY_RUNS:
        car = label.startswith("odometry")
        pooled: dict[str, list[float]] = {"floor": [], "monitor": []}
        for i, chunk in enumerate(chunks):
            part = [states[j] for j in chunk]
            for kind, cls in (("floor", Floor), ("monitor", Monitor)):
                target = cls(f"/bench{secrets.token_hex(3)}", queue_depth(rate), car)
                streams, key = car_streams(target, part, rate, params) if car \
                    else vehicle_state_streams(target, part)
                print(f"nodes bench: {len(part)} {'car samples' if car else 'states'} at "
                      f"{rate:g} Hz through the {kind} (round {i + 1}/{rounds}) ...", flush=True)
                run = latency_run(node, executor, target, streams, rate, queue_depth(rate), key)
                run["exit_code"] = target.stop()
                pooled[kind] += run.pop("latencies_ms")
                runs[f"{label}_{kind}_{i + 1}"] = run
                print(f"  p50 {run['p50_ms']:.3f} ms, p99 {run['p99_ms']:.3f} ms, "
                      f"dropped {run['dropped']}, callback p50 {run['callback_us_p50']} us",
                      flush=True)
        for kind, suffix in (("monitor", ""), ("floor", "_floor")):
            summary = _summary(pooled[kind])
            results[f"latency_p50_ms_{label}{suffix}"] = summary["p50_ms"]
            results[f"latency_p99_ms_{label}{suffix}"] = summary["p99_ms"]
            runs[f"{label}_{kind}"] = summary
        results[f"latency_added_p50_ms_{label}"] = (results[f"latency_p50_ms_{label}"]
                                                    - results[f"latency_p50_ms_{label}_floor"])
    results["dropped"] = sum(r["dropped"] for k, r in runs.items() if "_monitor_" in k)
    results["dropped_floor"] = sum(r["dropped"] for k, r in runs.items() if "_floor_" in k)
    results["latency_runs"] = runs


def _time_each(calls: list[Callable[[], None]]) -> list[float]:
    """The cost of each call [us] (perf_counter around it)."""
    costs = []
    for call in calls:
        t = time.perf_counter()
        call()
        costs.append(1e6 * (time.perf_counter() - t))
    return costs


def _profile_top(calls: list[Callable[[], None]], n: int = 12) -> list[str]:
    """cProfile of ``calls``: the ``n`` functions with the most own time, as text lines."""
    import cProfile
    import io
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    for call in calls:
        call()
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(n)
    site = str(Path(np.__file__).parents[1]) + "/"  # site-packages
    return [line.rstrip().replace(str(REPO) + "/", "").replace(site, "")
            for line in out.getvalue().splitlines()
            if line.strip() and ("{" in line or "/" in line) and "ncalls" not in line][:n]


def path_cost_figures(context, params, states: list, results: dict) -> None:
    """The monitor's per-message cost in process, side by side on the same samples: the
    VehicleState path (``monitor_cost_us``: its state callback) and the input layer's path
    (``input_cost_us``: per trigger, the Odometry and the Imu callbacks, the steering and the
    friction every tenth sample, as in the latency run), each with a cProfile breakdown."""
    ns = f"/bench{secrets.token_hex(3)}"
    mon = MonitorNode(context=context, node_name="bench_monitor", namespace=ns)
    msgs = [state_to_msg(s, k, "base_link", True) for k, s in enumerate(states)]
    state_calls = [lambda m=m: mon._on_state(m) for m in msgs]
    costs = _time_each(state_calls)
    results["monitor_cost_us"] = statistics.median(costs)
    results["monitor_cost_us_p99"] = percentile(costs, 99)
    results["monitor_cost_us_mean"] = statistics.fmean(costs)
    results["monitor_profile"] = _profile_top(state_calls[:2000])
    results["monitor_counts"] = dict(mon.counts)
    mon.destroy_node()
    rear = load_preset(REPO / "config/vehicle.yaml").model.vehicle.rear_axle_distance
    car = MonitorNode(context=context, node_name="bench_input_monitor", namespace=ns,
                      parameter_overrides=[
                          Parameter("inputs.profile", value="odometry+imu"),
                          Parameter("inputs.cg_offset_x", value=float(rear)),
                          Parameter("inputs.friction.topic", value=f"{ns}/friction"),
                          Parameter("inputs.friction.type", value="std_msgs/msg/Float64"),
                          Parameter("inputs.friction.field", value="data")])
    subs = car.state_subscription
    on = {topic: subs._callback(topic) for topic in car.layer.topics()}
    sensors, frames = CarSensors(params), CarFrames()
    calls, triggers = [], []
    for k, s in enumerate(states):
        c = replace(sensors.truth(s), time=_T0 + k / 1000.0)
        odom, imu = odometry_msg(c, frames), imu_msg(c, frames)
        if k % 10 == 0:  # outside the timed trigger, as they arrive apart from it
            calls.append(lambda c=c, s=s: (on["/steering_angle"](Float64(data=c.steering_angle)),
                                          on[f"{ns}/friction"](Float64(data=s.mu))))
        triggers.append(lambda o=odom, i=imu: (on["/odom"](o), on["/imu"](i)))
    for k, trigger in enumerate(triggers):  # the steering/friction before their trigger
        if k % 10 == 0:
            calls[k // 10]()
        trigger()  # warm: the first ones find no steering yet (STALE)
        if k >= 50:
            break
    costs = []
    for k, trigger in enumerate(triggers):
        if k % 10 == 0:
            calls[k // 10]()
        t = time.perf_counter()
        trigger()
        costs.append(1e6 * (time.perf_counter() - t))
    results["input_cost_us"] = statistics.median(costs)
    results["input_cost_us_p99"] = percentile(costs, 99)
    results["input_cost_us_mean"] = statistics.fmean(costs)
    results["input_to_state_cost_ratio"] = results["input_cost_us"] / results["monitor_cost_us"]
    results["input_profile"] = _profile_top(triggers[:2000])
    results["input_counts"] = dict(car.counts)  # statuses, invalid and stale among them
    car.destroy_node()


def cost_figures(context, node: Node, executor, params, states: list, args, results: dict
                 ) -> None:
    """monitor_cost_us (our monitor node's callback, in process) and naive_cost_us (over
    DDS), into ``results``."""
    path_cost_figures(context, params, states, results)
    
    # ---- the naive monitor: calibrate, then over DDS at half its throughput
    sample = states[:: max(1, len(states) // args.naive_messages)][:args.naive_messages]
    t = time.perf_counter()
    for s in sample[:3]:
        naive_assess(params, s.steering_angle, s.longitudinal_speed, s.sideslip_angle,
                     s.yaw_rate, s.mu)
    calib = (time.perf_counter() - t) / 3
    naive_rate = 0.5 / calib
    topic = f"/bench{secrets.token_hex(3)}/naive"
    naive = NaiveMonitorNode(context, params, topic)
    executor.add_node(naive)
    pub = node.create_publisher(VehicleState, topic, control_loop_qos("reliable", 100))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    print(f"nodes bench: naive monitor, {len(sample)} states at {naive_rate:.2f} Hz ...",
          flush=True)
    for k, s in enumerate(sample):
        pub.publish(state_to_msg(s, k, "base_link", True))
        next_at = time.monotonic() + 1.0 / naive_rate
        while time.monotonic() < next_at or len(naive.costs_us) <= k:
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > next_at + 30:
                break
    results["naive_cost_us"] = statistics.median(naive.costs_us)
    results["naive_messages"] = len(naive.costs_us)
    results["naive_rate_hz"] = naive_rate
    results["cost_ratio"] = results["naive_cost_us"] / results["monitor_cost_us"]
    executor.remove_node(naive)
    naive.destroy_node()


def rtf_figures(params, args, results: dict) -> None:
    """The simulator's real-time factors, into ``results``: the installed executable
    free-running, and VehicleSimulator.step alone."""
    for rate, key in ((100.0, "simulator_rtf"), (1000.0, "simulator_rtf_1khz")):
        results[key], results[key + "_details"] = simulator_rtf(rate, args.rtf_duration)
        print(f"nodes bench: simulator free-running at {rate:g} Hz: real-time factor "
              f"{results[key]:.1f}", flush=True)
    sim = VehicleSimulator(params)
    ramp = SineWithDwell(speed=20.0, amplitude=0.02)
    n = 20000
    t = time.perf_counter()
    for _ in range(n):
        sim.step(ramp)
    results["simulator_rtf_core"] = n * sim.options.step / (time.perf_counter() - t)


def simulator_rtf(rate: float, duration: float) -> tuple[float, dict]:
    """Free-run the installed simulator for ``duration`` simulated s; RTF from received stamps."""
    ns = f"/bench{secrets.token_hex(3)}"
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node(f"bench_rtf_{secrets.token_hex(3)}", context=context)
    executor = make_executor(context)
    executor.add_node(node)
    seen: list[tuple[float, float]] = []

    def on_state(msg: VehicleState) -> None:
        seen.append((time.monotonic(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec))

    node.create_subscription(VehicleState, f"{ns}/vehstab/state", on_state,
                             control_loop_qos("best_effort", 1000))
    proc = subprocess.Popen(
        [str(LIB / "simulator"), "--ros-args", "-r", f"__ns:={ns}",
         "-p", "real_time_factor:=0.0", "-p", f"rate:={rate}",
         "-p", f"duration:={duration}", "-p", "wait_for_subscribers:=1",
         "-p", "manoeuvre.type:=sine_with_dwell", "-p", "publish_clock:=false"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 600
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    (w0, s0), (w1, s1) = seen[0], seen[-1]
    rtf = (s1 - s0) / (w1 - w0)
    return rtf, {"rate_hz": rate, "simulated_s": s1 - s0, "wall_s": w1 - w0,
                 "states_received": len(seen), "states_published": int(round(duration * rate)) + 1,
                 "exit_code": proc.returncode}


if __name__ == "__main__":
    sys.exit(main())
