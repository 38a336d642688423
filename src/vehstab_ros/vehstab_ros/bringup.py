"""``bringup``: simulator and monitor in one process, on one executor (:mod:`vehstab_ros.executors`).

``ros2 run vehstab_ros bringup [--ros-args --params-file <share>/config/vehicle.yaml ...]``

The nodes of :data:`NODES` are created in order with the same parameters (the process's
``--ros-args`` apply to every node), plus an observer node (``bringup``) that subscribes the states
and statuses and runs the scenario: the simulator's manoeuvre (default: ramp steer at 20 m/s on
the wet road, mu = 0.3) until the monitor warns, then the loss of control; it stops
``bringup.after_spin`` simulated seconds after the spin (or at ``bringup.max_duration``), prints a
short summary and writes ``<bringup.output_directory>/summary.json`` (default ``out/``):

* ``first_warning_s``: stamp of the first state the monitor rated LOW_MARGIN, SUBCRITICAL or
  UNSTABLE; ``left_basin_s``: of the first one rated UNSTABLE (no stable equilibrium at the inputs,
  or the state outside its basin);
* ``spin_s``: the first state with |beta| beyond ``simulator.spin_out_sideslip_angle``, judged
  from the published trajectory alone;
* times are simulated seconds from the start (the first state has stamp 0); ``null`` = never.

Adding a node to the bring-up is one entry in :data:`NODES` (a name and a factory taking
``context`` and returning an rclpy Node).

``bringup.scenario: stack`` runs the integration path instead (:data:`STACK_NODES`): the
simulator publishes what a car publishes (``simulator.outputs: car``: Odometry + Imu +
steering), the ``estimator`` node reads those topics (the bring-up wires its inputs to the
simulator's car topics) and publishes VehicleState with the estimated beta on
``vehstab/state``, which the monitor assesses; the recorder also records the car topics.
The spin is still judged on the simulator's true trajectory.

A recorder (:mod:`vehstab_ros.recorder`) records the nodes' topics into the output directory:
``vehstab_<UTC>_0001.mcap``, converted at the end into ``vehstab_<UTC>_0001.rrd`` with the
monitor's region as overlays; ``summary.json`` lists both under ``logs``.
``bringup --rerun [URL|spawn]`` also streams the views live to a rerun viewer
(:mod:`vehstab_ros.bringup_logs`).
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from vehstab_core.region.assess import Level
from vehstab_core.errors import VehstabError
from vehstab_msgs.msg import StabilityStatus

from vehstab_ros import topics
from vehstab_ros.bringup_logs import finish_logs, make_bridge, make_recorder, split_rerun_flag
from vehstab_ros.estimator import EstimatorNode
from vehstab_ros.executors import EXECUTOR_KINDS, make_executor
from vehstab_ros.messages import stamp_to_seconds
from vehstab_ros.monitor import MonitorNode
from vehstab_ros.qos import control_loop_qos
from vehstab_ros.runner import freeze_startup_objects, sigint_received, sigint_stops
from vehstab_ros.settings import ParamSpec, SettingsError, declare, declare_preset
from vehstab_ros.simulator import SimulatorNode

__all__ = ["NodeEntry", "NODES", "STACK_NODES", "SCENARIOS", "BRINGUP_SPECS", "ScenarioRecord",
           "ObserverNode", "run", "main"]


@dataclass(frozen=True)
class NodeEntry:
    """A node of the bring-up.

    ``factory(context=..., parameter_overrides=...)`` returns the rclpy Node (the node classes
    of this package take exactly these); ``subscribes_state``: the simulator waits for this
    node's state subscription before its clock starts.
    """

    name: str
    factory: Callable[..., Node]
    subscribes_state: bool = False


NODES: list[NodeEntry] = [
    NodeEntry("monitor", MonitorNode, subscribes_state=True),  # first: may compute its region
    NodeEntry("simulator", SimulatorNode),
]
"""The nodes, in creation order (the simulator last, so that its clock starts when all exist)."""

STACK_NODES: list[NodeEntry] = [
    NodeEntry("monitor", MonitorNode),
    NodeEntry("simulator", SimulatorNode),
    # after the simulator: its inputs are wired to the simulator's car topics; the simulator
    # waits for its IMU subscription (nothing runs before the executor spins)
    NodeEntry("estimator", EstimatorNode, subscribes_state=True),
]
"""The nodes of ``bringup.scenario: stack``, in creation order."""

SCENARIOS = ("vehicle_state", "stack")
"""Values of ``bringup.scenario``."""

_B = "bringup."
BRINGUP_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_B + "scenario", "vehicle_state", "vehicle_state: simulator -> VehicleState -> "
              "monitor; stack: simulator -> car topics (Odometry + Imu + steering) -> "
              "estimator -> VehicleState -> monitor (the integration path)", choices=SCENARIOS),
    ParamSpec(_B + "output_directory", "out", "directory of summary.json (relative to the "
              "working directory)"),
    ParamSpec(_B + "after_spin", 1.0, "simulated time to go on after the spin", (0.0, 3600.0),
              unit="s"),
    ParamSpec(_B + "max_duration", 60.0, "simulated time after which the scenario ends without a "
              "spin", (0.1, 1e6), unit="s"),
    ParamSpec(_B + "wall_timeout", 600.0, "wall-clock limit of the whole run", (1.0, 86400.0),
              unit="s"),
    ParamSpec(_B + "executor", "events", "executor of the process: events (rclpy's "
              "EventsExecutor; single_threaded where rclpy lacks it), single_threaded or "
              "multi_threaded", choices=EXECUTOR_KINDS),
    ParamSpec(_B + "threads", 2, "threads of the multi_threaded executor", (1, 64)),
    ParamSpec(_B + "queue_depth", 1000, "KEEP_LAST depth of the state and status queues inside "
              "the bring-up (overrides simulator.qos.depth, monitor.state_depth and "
              "monitor.qos.depth): a summary needs every state, latency matters less", (1, 100000)),
)

_WARNING_LEVELS = (Level.LOW_MARGIN, Level.SUBCRITICAL, Level.UNSTABLE)


@dataclass
class ScenarioRecord:
    """What the observer saw (no ROS): events in simulated time, transitions, counts."""

    spin_bound: float
    first_warning_s: float | None = None
    first_warning_level: str | None = None
    first_warning_reason: str | None = None
    left_basin_s: float | None = None
    left_basin_reason: str | None = None
    spin_s: float | None = None
    spin_steering_angle: float | None = None
    last_state_s: float = math.nan
    last_state_sequence: int = -1
    states: int = 0
    statuses: int = 0
    lost_states: int = 0
    transitions: list[tuple[str, float]] = field(default_factory=list)
    _steering: dict[int, float] = field(default_factory=dict, repr=False)
    _first_warning_sequence: int | None = field(default=None, repr=False)
    _left_basin_sequence: int | None = field(default=None, repr=False)
    _assessed: set[int] = field(default_factory=set, repr=False)

    def on_state(self, sequence: int, stamp: float, sideslip_angle: float,
                 steering_angle: float) -> None:
        """A state as published."""
        if self.last_state_sequence >= 0 and sequence > self.last_state_sequence + 1:
            self.lost_states += sequence - self.last_state_sequence - 1
        self.last_state_sequence = max(self.last_state_sequence, sequence)
        self.last_state_s = stamp
        self.states += 1
        self._steering[sequence] = steering_angle
        if self.spin_s is None and abs(sideslip_angle) > self.spin_bound:
            self.spin_s, self.spin_steering_angle = stamp, steering_angle

    def on_status(self, level: int, source_sequence: int, source_stamp: float,
                  reason: str = "") -> None:
        """A status of the monitor."""
        self.statuses += 1
        lv = Level(level)
        if lv is not Level.STALE:
            self._assessed.add(source_sequence)
        if not self.transitions or self.transitions[-1][0] != lv.name:
            self.transitions.append((lv.name, source_stamp))
        # A status may arrive before the state it assesses: look its steering angle up later.
        if lv in _WARNING_LEVELS and self.first_warning_s is None:
            self.first_warning_s, self.first_warning_level = source_stamp, lv.name
            self._first_warning_sequence, self.first_warning_reason = source_sequence, reason
        if lv is Level.UNSTABLE and self.left_basin_s is None:
            self.left_basin_s, self._left_basin_sequence = source_stamp, source_sequence
            self.left_basin_reason = reason

    @property
    def unassessed_states(self) -> int:
        """States seen without a status for them (so far)."""
        return sum(1 for s in self._steering if s not in self._assessed)

    def to_dict(self) -> dict[str, Any]:
        """The summary fields (JSON-ready)."""
        d = {k: v for k, v in asdict(self).items() if not k.startswith("_")}
        d["first_warning_steering_angle"] = self._steering.get(self._first_warning_sequence)
        d["left_basin_steering_angle"] = self._steering.get(self._left_basin_sequence)
        d["transitions"] = [list(t) for t in self.transitions]
        d["unassessed_states"] = self.unassessed_states
        d["lead_time_s"] = (None if self.first_warning_s is None or self.spin_s is None
                            else self.spin_s - self.first_warning_s)
        return d


class ObserverNode(Node):
    """Records the published states (in process) and the statuses (over DDS); knows when to stop.

    The states come from the simulator's ``sample_listeners`` (exactly what it publishes),
    which spares the executor one DDS callback per state; the statuses are subscribed.
    """

    def __init__(self, *, context=None, stability_topic: str, spin_bound: float,
                 node_name: str = "bringup", **node_options) -> None:
        super().__init__(node_name, context=context, **node_options)
        self.preset, defaults = declare_preset(self)
        self.settings = declare(self, BRINGUP_SPECS, defaults)
        self.record = ScenarioRecord(spin_bound=spin_bound)
        self._lock = threading.Lock()
        self.status_subscription = self.create_subscription(
            StabilityStatus, stability_topic, self._on_status, control_loop_qos("reliable", 1000),
            callback_group=MutuallyExclusiveCallbackGroup())

    def on_sample(self, sequence: int, sample) -> None:
        """A state the simulator published (called in its thread)."""
        with self._lock:
            self.record.on_state(sequence, sample.time, sample.sideslip_angle,
                                 sample.steering_angle)

    def _on_status(self, msg: StabilityStatus) -> None:
        with self._lock:
            self.record.on_status(msg.level, msg.source_sequence,
                                  stamp_to_seconds(msg.source_stamp), msg.reason)

    def scenario_over(self) -> bool:
        """Spin seen and ``after_spin`` simulated, or ``max_duration`` reached."""
        r = self.record
        if r.spin_s is not None and r.last_state_s >= r.spin_s + self.settings[_B + "after_spin"]:
            return True
        return r.last_state_s >= self.settings[_B + "max_duration"]


def _summary_lines(summary: dict[str, Any]) -> list[str]:
    rec = summary["record"]
    sc = summary["scenario"]
    head = (f"preset {summary['preset']}: {sc['manoeuvre']['type']} at "
            f"{sc['manoeuvre'].get('speed', float('nan')):g} m/s, mu {sc['mu']:g}, "
            f"{sc['rate']:g} Hz")
    if sc.get("kind") == "stack":
        head += "; stack: car topics -> estimator -> monitor"
    lines = [head]

    def at(t, what):
        return f"t = {t:7.3f} s  {what}" if t is not None else f"never     {what}"

    def rad(v):
        return "" if v is None else f" (delta = {v:.4f} rad)"

    lines.append(at(rec["first_warning_s"], f"first warning: {rec['first_warning_level'] or '-'}"
                    + rad(rec["first_warning_steering_angle"])))
    if rec["first_warning_reason"]:
        lines.append(f"            ({rec['first_warning_reason']})")
    lines.append(at(rec["left_basin_s"], "UNSTABLE" + rad(rec["left_basin_steering_angle"])))
    if rec["left_basin_reason"]:
        lines.append(f"            ({rec['left_basin_reason']})")
    lines.append(at(rec["spin_s"], f"spin: |beta| > {rec['spin_bound']:g} rad"
                    + rad(rec["spin_steering_angle"])))
    if rec["lead_time_s"] is not None:
        lines.append(f"warned {rec['lead_time_s']:.2f} s before the spin")
    lines.append(f"{rec['states']} states, {rec['statuses']} statuses, {rec['lost_states']} "
                 f"states lost, {rec['unassessed_states']} without a status; levels "
                 + " -> ".join(name for name, _ in rec["transitions"]))
    lines.append(f"simulated {summary['simulated_s']:.2f} s in {summary['wall_s']:.2f} s wall")
    return lines


def _bringup_setting(context, name: str):
    """One ``bringup.*`` parameter, read before the nodes exist (a throw-away node declares it)."""
    probe = Node("bringup", context=context, start_parameter_services=False)
    try:
        _, defaults = declare_preset(probe)
        return declare(probe, [s for s in BRINGUP_SPECS if s.name == _B + name], defaults)[
            _B + name]
    finally:
        probe.destroy_node()


@dataclass
class _Graph:
    """The bring-up's nodes, as the scenario loop and the summary use them."""

    sim: SimulatorNode
    mon: MonitorNode
    estimator: EstimatorNode | None
    observer: ObserverNode
    recorder: Node
    state_topic: str
    status_topic: str


def _node_overrides(context, entries: list[NodeEntry], stack: bool
                    ) -> dict[str, list[Parameter]]:
    """Per node name, the parameters the bring-up sets for it."""
    # The simulator's clock starts once every state subscriber of the process (and the
    # observer's) has matched, so that no node misses the first states.
    depth = _bringup_setting(context, "queue_depth")
    out = {
        "simulator": [Parameter("wait_for_subscribers", Parameter.Type.INTEGER,
                                sum(e.subscribes_state for e in entries)),
                      Parameter("qos.depth", Parameter.Type.INTEGER, depth)],
        "monitor": [Parameter("state_depth", Parameter.Type.INTEGER, depth),
                    Parameter("qos.depth", Parameter.Type.INTEGER, depth)]}
    if stack:
        out["simulator"].append(Parameter("outputs", Parameter.Type.STRING, "car"))
        out["estimator"] = [Parameter("input_depth", Parameter.Type.INTEGER, depth),
                            Parameter("qos.depth", Parameter.Type.INTEGER, depth)]
    return out


_CAR_INPUTS = {topics.ODOMETRY: ("longitudinal_speed", "lateral_velocity"),
               topics.IMU: ("yaw_rate", "lateral_acceleration"),
               topics.STEERING: ("steering_angle",)}
"""The simulator's car topic -> the estimator's inputs read from it (profile odometry+imu)."""


def _car_topics(sim: SimulatorNode) -> list[str]:
    """The simulator's car topics, fully qualified (its namespace and remappings applied)."""
    return [sim.resolve_topic_name(name) for name in _CAR_INPUTS]


def _stack_wiring(sim: SimulatorNode) -> list[Parameter]:
    """The estimator's inputs on the simulator's car topics (its output, vehstab/state, is the
    monitor's input by name). The simulator's Imu carries no a_x (its linear_acceleration.x is
    0 whatever the speed does), so the a_x input is turned off: the filter uses dV_x/dt."""
    return [Parameter(f"inputs.{quantity}.topic", Parameter.Type.STRING,
                      sim.resolve_topic_name(name))
            for name, quantities in _CAR_INPUTS.items() for quantity in quantities] + [
        Parameter("inputs.longitudinal_acceleration.topic", Parameter.Type.STRING, "")]


def _make_nodes(context, nodes: list[Node], entries: list[NodeEntry], stack: bool
                ) -> dict[str, Node]:
    """Create ``entries`` in order (appending each to ``nodes``); name -> node."""
    overrides = _node_overrides(context, entries, stack)
    by_name: dict[str, Node] = {}
    for entry in entries:
        extra = overrides.get(entry.name, [])
        if entry.name == "estimator":
            extra = extra + _stack_wiring(by_name["simulator"])
        # No parameter services in here: each node's seven services would be in every wait
        # set of the executor, which costs more than the nodes' own work at 100 Hz.
        node = entry.factory(context=context, parameter_overrides=extra or None,
                             start_parameter_services=False)
        nodes.append(node)
        by_name[entry.name] = node
    return by_name


def _build_graph(context, nodes: list[Node], rerun_target: str | None) -> _Graph:
    """Create the nodes of :data:`NODES`, the observer, the recorder (and the rerun bridge),
    appending each to ``nodes`` as it is made (so that a failure half-way destroys those made)."""
    stack = _bringup_setting(context, "scenario") == "stack"
    by_name = _make_nodes(context, nodes, STACK_NODES if stack else NODES, stack)
    sim, mon, est = by_name["simulator"], by_name["monitor"], by_name.get("estimator")
    observer = ObserverNode(
        context=context, stability_topic=mon.stability_topic,
        spin_bound=sim.sim.options.spin_out_sideslip_angle,
        start_parameter_services=False)
    sim.sample_listeners.append(observer.on_sample)
    # the monitor must have subscribed (it does once it has seen the simulator), and its
    # statuses must reach the observer, from the first state on
    sim.start_conditions.append(lambda: mon.state_subscription.publisher_count() >= 1)
    sim.start_conditions.append(
        lambda: observer.status_subscription.get_publisher_count() >= 1)
    if est is not None:  # and every car topic has reached the estimator
        sim.start_conditions.append(lambda: est.input_subscriptions.publisher_count()
                                    >= len(est.layer.topics()))
    nodes.append(observer)
    # The recorder: the nodes' topics, into the output directory, from the first state on.
    state_topic = mon.state_topic  # the simulator's (or in the stack, the estimator's) output
    rec = make_recorder(context, sim, mon, observer.settings[_B + "output_directory"],
                        state_topic=state_topic,
                        extra_topics=_car_topics(sim) if stack else (),
                        start_parameter_services=False)
    nodes.append(rec)
    status_topic = observer.status_subscription.topic_name
    sim.start_conditions.append(
        lambda: rec.subscribed(state_topic) and rec.subscribed(status_topic))
    if rerun_target is not None:
        nodes.append(make_bridge(context, rerun_target, mon.region_choice.path,
                                 start_parameter_services=False))
    return _Graph(sim, mon, est, observer, rec, state_topic, status_topic)


def _spin_scenario(context, executor, g: _Graph, started: float) -> bool:
    """Spin until the scenario is over, then drain the last statuses (into the log too);
    whether it was interrupted (SIGINT or an external shutdown)."""
    observer, sim, rec = g.observer, g.sim, g.recorder
    wall_timeout = observer.settings[_B + "wall_timeout"]
    interrupted = False
    try:
        freeze_startup_objects()  # inside: a SIGINT during the collection ends it cleanly
        while context.ok() and not observer.scenario_over() and not sim.finished \
                and time.monotonic() - started < wall_timeout and not sigint_received():
            executor.spin_once(timeout_sec=0.1)
        if sigint_received():
            return True  # the interrupt was swallowed (runner.sigint_received): stop here too
        sim.stop()  # no more states; let the statuses of the last ones arrive (bounded)
        drain_until = time.monotonic() + 2.0
        while context.ok() and observer.record.unassessed_states \
                and time.monotonic() < drain_until:
            executor.spin_once(timeout_sec=0.05)
        r = observer.record
        while context.ok() and time.monotonic() < drain_until and (  # and into the log
                rec.received(g.state_topic) < r.states
                or rec.received(g.status_topic) < r.statuses):
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    return interrupted or not context.ok()  # SIGINT shuts the context down


def _write_summary(g: _Graph, wall_s: float, interrupted: bool) -> None:
    """Write ``summary.json`` (with the finished logs) and print its lines."""
    summary = _summary(g.observer, g.sim, g.mon, wall_s, interrupted)
    summary["logs"] = finish_logs(g.recorder, g.mon.region_choice.region)
    out = Path(g.observer.settings[_B + "output_directory"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    for line in _summary_lines(summary):
        print(f"bringup: {line}")
    print(f"bringup: wrote {out / 'summary.json'}")


def run(argv: Sequence[str] | None = None) -> int:
    """Run the bring-up; return the exit status (0 also after SIGINT; 2 bad parameter)."""
    argv = list(sys.argv if argv is None else argv)
    argv, rerun_target = split_rerun_flag(argv)
    sigint_stops()
    context = rclpy.context.Context()
    rclpy.init(args=argv, context=context)
    nodes: list[Node] = []
    started = time.monotonic()
    try:
        try:
            g = _build_graph(context, nodes, rerun_target)
        except SettingsError as exc:
            print(f"bringup: invalid parameter: {exc}", file=sys.stderr)
            return 2
        except VehstabError as exc:
            print(f"bringup: {exc}", file=sys.stderr)
            return 1
        executor = make_executor(context, g.observer.settings[_B + "executor"],
                                 g.observer.settings[_B + "threads"])
        for node in nodes:
            executor.add_node(node)
        interrupted = _spin_scenario(context, executor, g, started)
        _write_summary(g, time.monotonic() - started, interrupted)
        executor.shutdown(timeout_sec=1.0)
        return 0
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _summary(observer: ObserverNode, sim: SimulatorNode, mon: MonitorNode, wall_s: float,
             interrupted: bool) -> dict[str, Any]:
    rec = observer.record.to_dict()
    return {
        "preset": observer.preset,
        "model_hash": mon.region_choice.region.hash,
        "scenario": {"kind": observer.settings[_B + "scenario"],
                     "manoeuvre": sim.manoeuvre.to_dict(), "mu": sim.mu,
                     "rate": 1.0 / sim.step,
                     "real_time_factor": sim.settings["simulator.real_time_factor"],
                     "true_vehicle": asdict(sim.sim.true_vehicle)},
        "spin_bound_rad": rec["spin_bound"],
        "first_warning_s": rec["first_warning_s"],
        "left_basin_s": rec["left_basin_s"],
        "spin_s": rec["spin_s"],
        "lead_time_s": rec["lead_time_s"],
        "simulated_s": rec["last_state_s"] if math.isfinite(rec["last_state_s"]) else 0.0,
        "wall_s": wall_s,
        "region": {"path": str(mon.region_choice.path), "source": mon.region_choice.source},
        "interrupted": interrupted,
        "record": rec,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run vehstab_ros bringup``."""
    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
