"""The installed simulator, monitor and bringup executables over real DDS.

Each test starts the executables of install/vehstab_ros/lib/vehstab_ros/ (what `ros2 run` execs)
as subprocesses on topics of its own, subscribes from the test, waits on conditions with
timeouts (never bare sleeps), and checks that SIGINT ends every process with exit status 0.
Counts are checked against simulated time (stamps and sequence numbers), never wall time.
"""
from __future__ import annotations

import json
import math
import re
import secrets
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from vehstab_core.region.assess import Level, assess
from vehstab_core.model.params import load_preset
from vehstab_core.region.table import load_region
from vehstab_msgs.msg import StabilityStatus, VehicleCommand, VehicleState
from vehstab_ros.messages import stamp_to_seconds
from vehstab_ros.qos import control_loop_qos

from log_nodes import RecordingProbe, p

pytestmark = [pytest.mark.ros]

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def region_path(tmp_path_factory) -> Path:
    from region_fixtures import region_for

    region = region_for("vehicle", tmp_path_factory.mktemp("region"))
    return region.path


@pytest.fixture
def topics() -> dict[str, str]:
    """A namespace of the test's own: the nodes' relative topics (vehstab/...) land in it."""
    ns = f"/t{secrets.token_hex(4)}"
    return {"ns": ns, "state": f"{ns}/vehstab/state", "stability": f"{ns}/vehstab/stability",
            "diagnostics": f"{ns}/diagnostics", "command": f"{ns}/vehstab/command",
            "friction": f"{ns}/vehstab/road_friction"}


def in_namespace(topics) -> list[str]:
    """The node in the test's namespace, and its /diagnostics remapped into it."""
    return ["-r", f"__ns:={topics['ns']}", "-r", f"/diagnostics:={topics['diagnostics']}"]


def simulator_args(topics, *extra: str) -> list[str]:
    return [*in_namespace(topics), *extra]


def monitor_args(topics, region: Path, *extra: str) -> list[str]:
    return [*in_namespace(topics), "-p", f"region_file:={region}", *extra]


# ---------------------------------------------------------------------------------------------
# simulator + monitor: the ramp steer end to end
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_ramp_steer_through_simulator_and_monitor(probe, processes, topics, region_path):
    rate, duration, stale = 100.0, 10.0, 1.0
    probe.subscribe(VehicleState, topics["state"])
    status_sub = probe.subscribe(StabilityStatus, topics["stability"])
    probe.subscribe(DiagnosticArray, topics["diagnostics"])
    states = probe.received[topics["state"]]
    statuses = probe.received[topics["stability"]]
    diagnostics = probe.received[topics["diagnostics"]]
    # Queues of 1000 (default 100): the test machines are shared, and a process starved for
    # more than half a second must not turn into a lost message here (the default's reasoning
    # is in docs/nodes.md); a monitor that is too slow overall still fails (backlog, STALE).
    deep = [*p("state_depth", 1000), *p("qos.depth", 1000)]
    # use_sim_time: the simulator's /clock drives the monitor's ROS clock (STALE stamps below)
    monitor = processes("monitor", *monitor_args(topics, region_path,
                                                 *p("stale_timeout", stale), *deep,
                                                 *p("use_sim_time", True)))
    # the monitor's statuses reach the probe before the first state is published; the simulator
    # waits for two state subscriptions (the probe's and the monitor's)
    assert probe.until(lambda: status_sub.get_publisher_count() >= 1, 30.0), monitor.output
    sim = processes("simulator", *simulator_args(
        topics, *p("real_time_factor", 2.0), *p("duration", duration),
        *p("rate", rate), *p("wait_for_subscribers", 2),
        *p("qos.depth", 1000)))
    n_expected = int(duration * rate) + 1
    assert probe.until(lambda: len(states) >= n_expected, 90.0), \
        f"{len(states)} states\n{sim.output}\n{monitor.output}"
    assert sim.wait(30.0) == 0, sim.output  # ended by itself at simulator.duration
    # (a STALE may also come before the first state: wait for the one after the last state)
    assert probe.until(lambda: any(s.level == StabilityStatus.STALE
                                   and s.source_sequence == n_expected - 1 for s in statuses),
                       20.0), monitor.output
    stale_seen_at = time.monotonic()
    # states arrive: one per step of simulated time, stamps k / rate, sequences 0..N-1
    assert [s.sequence for s in states] == list(range(n_expected))
    assert all(abs(stamp_to_seconds(s.header.stamp) - k / rate) < 1e-9
               for k, s in enumerate(states))
    assert stamp_to_seconds(states[-1].header.stamp) == pytest.approx(duration)
    # one status per state, by sequence number, carrying the state's stamp
    assessed = [s for s in statuses if s.level != StabilityStatus.STALE]
    assert sorted(s.source_sequence for s in assessed) == list(range(n_expected))
    by_seq = {s.sequence: s for s in states}
    assert all(s.source_stamp == by_seq[s.source_sequence].header.stamp for s in assessed)
    assert all(s.header.stamp == s.source_stamp for s in assessed)  # stamped with its state
    seqs = [s.sequence for s in statuses]  # (a STALE before the first state may precede them)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    # the ramp goes STABLE -> LOW_MARGIN -> UNSTABLE, in that order
    levels = [s.level for s in sorted(assessed, key=lambda s: s.source_sequence)]
    first = {lv: levels.index(lv) for lv in (StabilityStatus.STABLE, StabilityStatus.LOW_MARGIN,
                                            StabilityStatus.UNSTABLE)}
    assert first[StabilityStatus.STABLE] < first[StabilityStatus.LOW_MARGIN] \
        < first[StabilityStatus.UNSTABLE], levels
    assert levels[0] == StabilityStatus.STABLE and levels[-1] == StabilityStatus.UNSTABLE
    # STALE once after the simulator stopped, not a flood
    probe.until(lambda: time.monotonic() - stale_seen_at > 2 * stale, 4 * stale)
    last_assessed = max(s.sequence for s in assessed)
    stale_statuses = [s for s in statuses if s.level == StabilityStatus.STALE]
    after = [s for s in stale_statuses if s.sequence > last_assessed]
    assert len(after) == 1 and after[0].source_sequence == n_expected - 1, \
        [(s.sequence, s.source_sequence) for s in stale_statuses]
    # ... stamped on the simulated clock, which stopped with the simulator at `duration`
    # (wall-clock time would be some 1.7e9 s)
    assert duration - 0.05 <= stamp_to_seconds(after[0].header.stamp) <= duration + 1e-6
    # diagnostics at 1 Hz on the steady clock: the last one says STALE
    assert probe.until(lambda: diagnostics and diagnostics[-1].status[0].level
                       == DiagnosticStatus.STALE, 5.0), [d.status[0].message for d in diagnostics]
    status = diagnostics[-1].status[0]  # "<node name>: <task>", as diagnostic_updater names
    assert (status.name, status.hardware_id) == ("monitor: lateral stability",
                                                 "vehstab preset vehicle")
    values = {kv.key: kv.value for kv in status.values}
    assert values["states"] == str(n_expected) and values["lost"] == "0"
    assert values["state_subscription_reliability"] == "reliable"
    assert monitor.stop() == 0, monitor.output


# ---------------------------------------------------------------------------------------------
# the monitor alone, fed by the test: INVALID, NOT_APPLICABLE, QoS compatibility
# ---------------------------------------------------------------------------------------------


def _state(seq: int, stamp: float, beta=0.0, r=0.0, delta=0.0, speed=20.0) -> VehicleState:
    msg = VehicleState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(round((stamp % 1) * 1e9))
    msg.sequence = seq
    msg.sideslip_angle, msg.yaw_rate, msg.steering_angle = beta, r, delta
    msg.longitudinal_speed = speed
    msg.friction_coefficient = 0.3
    return msg


@pytest.mark.parametrize("reliability", ["reliable", "best_effort"])
def test_monitor_invalid_low_speed_and_publisher_qos(probe, processes, topics, region_path,
                                                     reliability):
    # loaded before the monitor starts: loading it between the monitor's start and the first
    # state took longer than the monitor's stale timeout on a busy machine (a STALE status
    # with source_sequence 0 then stood for state 0)
    region = load_region(region_path, load_preset(REPO / "config/vehicle.yaml").hash)
    probe.subscribe(StabilityStatus, topics["stability"])
    statuses = probe.received[topics["stability"]]
    pub = probe.node.create_publisher(VehicleState, topics["state"],
                                      control_loop_qos(reliability, 100))
    monitor = processes("monitor", *monitor_args(topics, region_path,
                                                 *p("hold_time", 0.0)))
    assert probe.until(lambda: pub.get_subscription_count() >= 1, 30.0), monitor.output
    assert monitor.wait_for_output(f"subscribing {reliability}", 5.0), monitor.output
    nan = float("nan")
    feed = [  # (state, expected level or None = what assess() says)
        (_state(0, 0.00), None),
        (_state(1, 0.01, beta=nan), Level.INVALID),
        (_state(2, 0.02, delta=0.01, beta=-0.004, r=0.05), None),  # assessed afresh
        (_state(3, 0.03, speed=1.0), Level.NOT_APPLICABLE),
        (_state(4, 0.04, speed=0.0), Level.INVALID),
        (_state(5, 0.05, r=math.inf), Level.INVALID),
        (_state(6, 0.06, speed=-3.0), Level.INVALID),
        (_state(7, 0.07), None),
    ]
    for msg, expected in feed:
        # re-publish until its status arrives (best effort may drop the very first ones)
        # (a STALE status before the first state, on a loaded machine, judges no state)
        def got() -> bool:
            if any(s.source_sequence == msg.sequence and s.level != Level.STALE
                   for s in statuses):
                return True
            pub.publish(msg)
            return False

        assert probe.until(got, 10.0), f"no status for state {msg.sequence}\n{monitor.output}"
    by_source = {}
    for s in statuses:
        if s.level != Level.STALE:
            by_source.setdefault(s.source_sequence, s)
    for msg, expected in feed:
        status = by_source[msg.sequence]
        if expected is None:
            expected = assess(region, msg.steering_angle, msg.longitudinal_speed,
                              msg.sideslip_angle, msg.yaw_rate, 0.3).level
            assert expected in (Level.STABLE, Level.LOW_MARGIN)
        assert status.level == int(expected), (msg.sequence, status.reason)
    assert "not finite" in by_source[1].reason and "longitudinal_speed" in by_source[4].reason
    assert monitor.alive()  # still running
    assert monitor.stop() == 0, monitor.output


def test_monitor_reports_stale_before_any_state(probe, processes, topics, region_path):
    """Also: started with SIGINT ignored (a shell's background job), SIGINT still stops it."""
    sub = probe.subscribe(StabilityStatus, topics["stability"])
    statuses = probe.received[topics["stability"]]
    monitor = processes("monitor", *monitor_args(topics, region_path,
                                                 *p("stale_timeout", 3.0)),
                        sigint_ignored=True)
    assert probe.until(lambda: sub.get_publisher_count() >= 1, 30.0), monitor.output
    assert not statuses  # matched before the timeout ...
    assert probe.until(lambda: statuses, 30.0), monitor.output  # ... then STALE
    assert statuses[0].level == StabilityStatus.STALE and len(statuses) == 1
    assert monitor.stop() == 0


# ---------------------------------------------------------------------------------------------
# the monitor as a managed (lifecycle) node, driven through ~/change_state over DDS
# ---------------------------------------------------------------------------------------------


class Lifecycle:
    """The lifecycle services of one node (``/<name>/change_state``, ``get_state``)."""

    def __init__(self, probe: RecordingProbe, node: str) -> None:
        self.probe = probe
        self.change = probe.node.create_client(ChangeState, f"{node}/change_state")
        self.get = probe.node.create_client(GetState, f"{node}/get_state")

    def _call(self, client, request):
        assert self.probe.until(client.service_is_ready, 30.0), client.srv_name
        future = client.call_async(request)
        assert self.probe.until(future.done, 120.0), client.srv_name
        return future.result()

    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def transition(self, transition_id: int) -> bool:
        return self._call(self.change, ChangeState.Request(
            transition=Transition(id=transition_id))).success


def test_monitor_lifecycle_through_change_state(probe, processes, topics, region_path,
                                                tmp_path):
    """--wait-for-manager: unconfigured until configured; inactive = silent (no status, no
    STALE); deactivate keeps the hysteresis; cleanup frees; a bad region fails configure."""
    name = f"lc_{topics['state'].split('/')[1]}"
    sub = probe.subscribe(StabilityStatus, topics["stability"])
    statuses = probe.received[topics["stability"]]
    pub = probe.node.create_publisher(VehicleState, topics["state"],
                                      control_loop_qos("reliable", 100))
    bad_region = tmp_path / "bad.vsr"
    bad_region.write_bytes(b"not a region file" * 10)
    # hold_time 1 s of message time: a better state 0.1 s after a worse one is held back
    mon = processes("monitor", *monitor_args(topics, region_path, *p("hold_time", 1.0),
                                             *p("stale_timeout", 0.3)),
                    "-r", f"__node:={name}", args=("--wait-for-manager",))
    bad = processes("monitor", *monitor_args(topics, bad_region), "-r", f"__node:={name}_bad",
                    args=("--wait-for-manager",))
    ns = topics["ns"]  # the nodes are in the test's namespace, their services too
    lc, lc_bad = Lifecycle(probe, f"{ns}/{name}"), Lifecycle(probe, f"{ns}/{name}_bad")
    assert lc.state() == "unconfigured" and sub.get_publisher_count() == 0, mon.output
    # configure fails on the corrupt region: FAILURE, still unconfigured, the reason logged
    assert not lc_bad.transition(Transition.TRANSITION_CONFIGURE)
    assert lc_bad.state() == "unconfigured"
    assert bad.wait_for_output(r"configure failed: .*bad\.vsr", 10.0), bad.output
    assert bad.stop() == 0 and "Traceback" not in bad.output, bad.output

    assert lc.transition(Transition.TRANSITION_CONFIGURE), mon.output
    assert lc.state() == "inactive" and "basin shapes ready" in mon.output
    assert probe.until(lambda: pub.get_subscription_count() >= 1
                       and sub.get_publisher_count() >= 1, 30.0), mon.output
    worse, better = _state(0, 0.0, delta=0.05), _state(1, 0.1)  # 0.1 s later, straight ahead
    pub.publish(worse)  # inactive: ignored, and no STALE either (stale_timeout 0.3 s)
    assert not probe.until(lambda: statuses, 1.5), [s.reason for s in statuses]

    assert lc.transition(Transition.TRANSITION_ACTIVATE) and lc.state() == "active"
    assert probe.until(lambda: _published_until_seen(pub, worse, statuses), 10.0), mon.output
    first = next(s for s in statuses if s.source_sequence == 0)
    held = first.level
    assert held != StabilityStatus.STABLE, first.reason
    assert lc.transition(Transition.TRANSITION_DEACTIVATE) and lc.state() == "inactive"
    pub.publish(better)  # ignored while inactive
    assert not probe.until(lambda: any(s.source_sequence == 1 for s in statuses), 1.0)
    assert lc.transition(Transition.TRANSITION_ACTIVATE)
    assert probe.until(lambda: _published_until_seen(pub, better, statuses), 10.0), mon.output
    # the hysteresis survived the deactivation: the better state is held at the worse level
    after = next(s for s in statuses if s.source_sequence == 1)
    assert after.level == held and "hysteresis" in after.reason, after.reason

    assert lc.transition(Transition.TRANSITION_DEACTIVATE)
    assert lc.transition(Transition.TRANSITION_CLEANUP) and lc.state() == "unconfigured"
    assert probe.until(lambda: sub.get_publisher_count() == 0
                       and pub.get_subscription_count() == 0, 10.0)  # freed
    assert lc.transition(Transition.TRANSITION_CONFIGURE) and lc.state() == "inactive"
    assert mon.stop() == 0 and "Traceback" not in mon.output, mon.output


def _published_until_seen(pub, msg: VehicleState, statuses: list) -> bool:
    if any(s.source_sequence == msg.sequence and s.level != StabilityStatus.STALE
           for s in statuses):
        return True
    pub.publish(msg)  # once more: the first may precede the subscription's match
    return False


def test_two_monitors_in_two_namespaces_side_by_side(probe, processes, region_path):
    """No topic parameter: the relative names follow the namespace (and a remap)."""
    from vehstab_ros.monitor import MonitorNode

    default = MonitorNode(context=probe.context, autostart=False)  # cheap: no region loaded
    try:  # the default namespace keeps the README's names
        assert (default.state_topic, default.stability_topic) == ("/vehstab/state",
                                                                  "/vehstab/stability")
    finally:
        default.destroy_node()
    cars = [f"/car{secrets.token_hex(3)}" for _ in range(2)]
    remapped = f"{cars[1]}/remapped_status"
    for car, extra in zip(cars, ([], ["-r", f"vehstab/stability:={remapped}"])):
        processes("monitor", *p("region_file", region_path), "-r", f"__ns:={car}",
                  *extra)
    outputs = [f"{cars[0]}/vehstab/stability", remapped]
    subs = [probe.subscribe(StabilityStatus, topic) for topic in outputs]
    pubs = [probe.node.create_publisher(VehicleState, f"{car}/vehstab/state",
                                        control_loop_qos("reliable", 100)) for car in cars]
    assert probe.until(lambda: all(pub.get_subscription_count() == 1 for pub in pubs)
                       and all(sub.get_publisher_count() == 1 for sub in subs), 60.0)
    assessed = [[s for s in probe.received[topic] if s.level != StabilityStatus.STALE]
                for topic in outputs]  # (snapshots; re-read below)

    def seen(k: int, seq: int) -> Callable[[], bool]:
        def check() -> bool:
            assessed[k] = [s for s in probe.received[outputs[k]]
                           if s.level != StabilityStatus.STALE]
            if any(s.source_sequence == seq for s in assessed[k]):
                return True
            pubs[k].publish(_state(seq, 0.01 * seq))
            return False
        return check

    assert probe.until(seen(0, 3), 20.0)
    assert probe.until(seen(1, 7), 20.0)
    # each monitor judged only its own car's states
    assert {s.source_sequence for s in assessed[0]} == {3}
    assert {s.source_sequence for s in assessed[1]} == {7}


# ---------------------------------------------------------------------------------------------
# the simulator alone: 1 kHz, clock, commands, friction, bad parameters
# ---------------------------------------------------------------------------------------------


def test_simulator_at_1khz_publishes_clock_and_states(probe, processes, topics):
    probe.subscribe(VehicleState, topics["state"])
    states = probe.received[topics["state"]]
    probe.received["/clock"] = []
    probe.node.create_subscription(Clock, "/clock", probe.received["/clock"].append,
                                   control_loop_qos("best_effort", 1000))
    # A reliable KEEP_LAST writer drops what is not yet acknowledged once its depth is full
    # (docs/nodes.md): at the default 100 (0.1 s at 1 kHz) a probe stalled that long on a busy
    # CI machine lost states. Lossless delivery is asked for, so the depth holds the whole run.
    sim = processes("simulator", *simulator_args(
        topics, *p("rate", 1000.0), *p("duration", 2.0), *p("qos.depth", 2001),
        *p("wait_for_subscribers", 1)))
    assert probe.until(lambda: len(states) >= 2001, 60.0), f"{len(states)}\n{sim.output}"
    assert sim.wait(20.0) == 0, sim.output
    assert [s.sequence for s in states] == list(range(2001))
    assert all(abs(stamp_to_seconds(s.header.stamp) - k / 1000) < 1e-9
               for k, s in enumerate(states))
    clocks = [stamp_to_seconds(c.clock) for c in probe.received["/clock"]]
    assert clocks and clocks == sorted(clocks) and max(clocks) <= 2.0 + 1e-9


def test_simulator_command_overrides_and_friction_at_run_time(probe, processes, topics):
    probe.subscribe(VehicleState, topics["state"])
    states = probe.received[topics["state"]]
    cmd_pub = probe.node.create_publisher(VehicleCommand, topics["command"], 10)
    mu_pub = probe.node.create_publisher(Float64, topics["friction"], 10)
    sim = processes("simulator", *simulator_args(
        topics, *p("manoeuvre.type", "constant"), *p("real_time_factor", 2.0),
        *p("max_acceleration", 2.0), *p("wait_for_subscribers", 1)))
    assert probe.until(lambda: states and cmd_pub.get_subscription_count() >= 1
                       and mu_pub.get_subscription_count() >= 1, 30.0), sim.output
    assert states[0].steering_angle == 0.0 and states[0].longitudinal_speed == 20.0
    cmd = VehicleCommand(steering_angle=0.01, longitudinal_speed=22.0)

    def commanded() -> bool:
        cmd_pub.publish(cmd)  # best-effort subscription: repeat until it is seen
        return states[-1].steering_angle == 0.01

    assert probe.until(commanded, 10.0), sim.output
    k0 = len(states) - 1
    assert probe.until(lambda: states[-1].longitudinal_speed >= 22.0, 10.0)
    ramp = states[k0:]
    dv = [b.longitudinal_speed - a.longitudinal_speed for a, b in zip(ramp, ramp[1:])]
    assert max(dv) <= 2.0 * 0.01 + 1e-12  # at most max_acceleration
    assert all(s.longitudinal_acceleration == pytest.approx(2.0) for s in ramp[1:5])

    def friction(value: float) -> Callable[[], bool]:
        def check() -> bool:
            mu_pub.publish(Float64(data=value))
            mu = states[-1].friction_coefficient
            return mu == value or (math.isnan(value) and mu == 0.3)
        return check

    assert probe.until(friction(0.8), 10.0)
    assert probe.until(friction(float("nan")), 10.0)  # NaN hands back to the manoeuvre's 0.3
    # the parameter simulator.mu, set at run time through the parameter service
    client = AsyncParameterClient(probe.node, f"{topics['ns']}/simulator")  # in its namespace
    assert client.wait_for_services(10.0)
    future = client.set_parameters([Parameter("mu", value=0.6)])
    assert probe.until(future.done, 10.0) and future.result().results[0].successful
    assert probe.until(lambda: states[-1].friction_coefficient == 0.6, 10.0)
    refused = client.set_parameters([Parameter("mu", value=5.0)])  # out of range
    assert probe.until(refused.done, 10.0) and not refused.result().results[0].successful
    assert sim.stop() == 0, sim.output


def test_simulator_free_runs_faster_than_real_time(probe, processes, topics):
    probe.subscribe(VehicleState, topics["state"])
    states = probe.received[topics["state"]]
    # Free-running outpaces this Python subscriber; a KEEP_LAST writer drops states not yet
    # acknowledged once its queue is full (7 of 2001 at depth 100 in one CI run), so the writer
    # keeps the whole run (docs/nodes.md: lossless free-run needs a depth of the run's states).
    sim = processes("simulator", *simulator_args(
        topics, *p("real_time_factor", 0.0), *p("duration", 20.0),
        *p("wait_for_subscribers", 1), *p("qos.depth", 2001)),
        sigint_ignored=True)
    assert probe.until(lambda: not sim.alive(), 60.0), sim.output
    assert sim.wait(5.0) == 0
    assert probe.until(lambda: len(states) >= 2001, 10.0), len(states)
    assert [s.sequence for s in states] == list(range(2001))
    assert "real-time factor free-run" in sim.output


@pytest.mark.parametrize("args, message", [
    (["-p", "rate:=-5.0"], r"invalid parameter: parameter rate"),
    (["-p", "manoeuvre.type:=drift"], r"parameter manoeuvre\.type: 'drift' is not one"),
    (["-p", "rate:=100"], r"parameter rate: wrong type"),
    (["-p", "model.vehicle.mass:=-1.0"], r"model\.vehicle\.mass: must be > 0"),
    (["-p", "preset:=nonexistent"], r"no preset 'nonexistent'"),
])
def test_simulator_refuses_invalid_parameters(processes, topics, args, message):
    sim = processes("simulator", *simulator_args(topics, *args))
    assert sim.wait(30.0) == 2, sim.output
    assert re.search(message, sim.output), sim.output
    assert "Traceback" not in sim.output


def test_monitor_refuses_a_corrupt_region_file(processes, topics, tmp_path):
    bad = tmp_path / "bad.vsr"
    bad.write_bytes(b"not a region file" * 10)
    mon = processes("monitor", *monitor_args(topics, bad))
    assert mon.wait(30.0) == 1, mon.output
    assert "bad.vsr" in mon.output and "Traceback" not in mon.output


@pytest.mark.slow
def test_monitor_computes_a_missing_region_once_and_caches_it(probe, processes, topics,
                                                              tmp_path):
    # other model values than any installed region: the monitor must compute its own (on a
    # small table: this test is about computing once and caching, not about the table)
    other = [*p("model.vehicle.mass", 1700.0), *p("model.region.steering_angle_max", 0.12),
             *p("model.region.speed_max", 40.0), *p("quick_region", True),
             *p("cache_directory", tmp_path)]
    args = [*in_namespace(topics), *other]
    first = processes("monitor", *args)
    assert first.wait_for_output(r"computing it once", 30.0), first.output
    assert first.wait_for_output(r"region .*\(computed", 300.0), first.output
    cached = list(tmp_path.glob("vehicle-*-quick.vsr"))
    assert len(cached) == 1
    assert first.stop() == 0, first.output
    second = processes("monitor", *args)
    assert second.wait_for_output(r"region .*\(cache,", 30.0), second.output
    assert "computing" not in second.output
    assert second.stop() == 0, second.output


# ---------------------------------------------------------------------------------------------
# bringup
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_bringup_runs_the_default_scenario(processes, topics, tmp_path, region_path):
    out = tmp_path / "out"
    run = processes("bringup", *simulator_args(topics, *p("real_time_factor", 1.0)),
                    *monitor_args(topics, region_path), *p("output_directory", out))
    assert run.wait(180.0) == 0, run.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["preset"] == "vehicle" and summary["scenario"]["manoeuvre"]["type"] == \
        "ramp_steer" and summary["scenario"]["manoeuvre"]["speed"] == 20.0
    assert summary["scenario"]["mu"] == 0.3
    assert 0 < summary["first_warning_s"] <= summary["left_basin_s"] < summary["spin_s"]
    assert summary["spin_bound_rad"] == 0.6 and not summary["interrupted"]
    rec = summary["record"]
    # every state published has its status (bringup.queue_depth absorbs executor stalls)
    assert rec["lost_states"] == 0 and rec["states"] > 800
    assert rec["unassessed_states"] == 0 and rec["statuses"] >= rec["states"], rec
    assert "bringup: wrote" in run.output and "warned" in run.output


def test_bringup_stack_scenario_goes_through_the_estimator(processes, topics, tmp_path,
                                                           region_path):
    """bringup.scenario stack: simulator -> car topics -> estimator -> monitor -> recorder."""
    out = tmp_path / "out"
    ns = topics["ns"]  # the car topics are relative too: <ns>/odom, <ns>/imu, ...
    run = processes("bringup", *simulator_args(topics, *p("real_time_factor", 4.0)),
                    *monitor_args(topics, region_path), *p("output_directory", out),
                    *p("scenario", "stack"), *p("max_duration", 3.0))
    assert run.wait(120.0) == 0, run.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["kind"] == "stack" and not summary["interrupted"]
    rec = summary["record"]
    # one estimated state per IMU message, each assessed (the first trigger may find another
    # car topic not yet arrived: no state for it)
    assert rec["lost_states"] == 0 and rec["states"] >= 300
    assert rec["unassessed_states"] <= 1 and rec["statuses"] >= rec["states"] - 1, rec
    assert "STABLE" in [name for name, _ in rec["transitions"]]
    messages = summary["logs"]["messages"]
    assert messages[topics["state"]] >= rec["states"] - 1  # the estimator's states, recorded
    assert all(messages[f"{ns}/{t}"] >= 300 for t in ("odom", "imu", "steering_angle"))
    assert summary["logs"]["rrd"] and not summary["logs"]["errors"]
    assert "stack: car topics -> estimator -> monitor" in run.output


def test_bringup_stops_cleanly_on_sigint(processes, topics, tmp_path, region_path):
    out = tmp_path / "out"
    run = processes("bringup", *simulator_args(topics, *p("manoeuvre.type", "constant")),
                    *monitor_args(topics, region_path), *p("output_directory", out),
                    sigint_ignored=True)
    assert run.wait_for_output(r"subscribing reliable", 60.0), run.output
    assert run.stop() == 0, run.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["spin_s"] is None
