"""The installed replay over real DDS: a recorded run replayed into a fresh monitor gives the same
levels in the same order; timing, remapping, /clock; bad files are one-line errors.

The recording comes from the installed simulator (ramp steer, 4x real time), monitor and recorder,
all subprocesses; the test only listens.
"""
from __future__ import annotations

import functools
import signal
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from vehstab_core.logs.reader import open_log  # noqa: E402
from vehstab_msgs.msg import StabilityStatus, VehicleState  # noqa: E402

from log_nodes import ros_args, started, unique_name, wait_for  # noqa: E402

STALE = StabilityStatus.STALE
SIM_SECONDS = 7.0


def runs(levels: list[int]) -> list[int]:
    """Consecutive repetitions collapsed: the sequence of levels passed through."""
    return [lv for i, lv in enumerate(levels) if i == 0 or levels[i - 1] != lv]


class Listener:
    """Statuses and states (and /clock) as the test sees them."""

    def __init__(self, context, stability_topic: str = "/vehstab/stability",
                 state_topic: str = "/vehstab/state") -> None:
        self.node = Node("test_replay_listener", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.statuses: list[StabilityStatus] = []
        self.states: list[VehicleState] = []
        self.clock: list[int] = []
        self.status_sub = self.node.create_subscription(StabilityStatus, stability_topic,
                                                        self.statuses.append, qos)
        self.state_sub = self.node.create_subscription(VehicleState, state_topic,
                                                       self.states.append, qos)
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin(self, slice_s: float) -> None:
        self.executor.spin_once(timeout_sec=slice_s)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory) -> Path:
    """A ramp-steer run (STABLE -> LOW_MARGIN -> UNSTABLE) recorded by the installed recorder."""
    tmp = tmp_path_factory.mktemp("recorded")
    out = tmp / "logs"
    with started("recorder", ros_args(output_dir=str(out),
                                      diagnostics_period_s=0.2), tmp) as rec, \
            started("monitor", [], tmp) as mon:
        sim_args = ros_args(real_time_factor=4.0, duration=SIM_SECONDS,
                            manoeuvre__rate=0.02, wait_for_subscribers=2,
                            wait_timeout=60.0)
        with started("simulator", sim_args, tmp) as sim:
            assert sim.wait(timeout_s=120.0) == 0, sim.output
        n_states = int(SIM_SECONDS * 100)
        # The monitor goes STALE once the states stop: by then it has answered every state and
        # the recorder has both streams.
        wait_for(lambda: "STALE: no vehicle state received for" in mon.output, timeout_s=60.0,
                 what="the monitor noticing the end of the run")
        assert rec.stop(signal.SIGINT) == 0, rec.output
        assert mon.stop(signal.SIGINT) == 0, mon.output
    (path,) = sorted(out.glob("*.mcap"))
    with open_log(path) as log:
        assert log.summary.topics["/vehstab/state"].message_count >= n_states
    return path


def recorded_levels(path: Path) -> tuple[list[int], int]:
    with open_log(path) as log:
        levels = [m.message.level for m in log.decoded_messages(["/vehstab/stability"])]
        states = log.summary.topics["/vehstab/state"].message_count
    return levels, states


def test_replay_into_a_fresh_monitor_reproduces_the_levels(recorded_run, ros_context, tmp_path):
    levels, n_states = recorded_levels(recorded_run)
    recorded = runs([lv for lv in levels if lv != STALE])
    assert len(set(recorded)) >= 3, recorded  # the run passes through at least three levels
    assert recorded[0] == StabilityStatus.STABLE and StabilityStatus.UNSTABLE in recorded
    # The listener takes the statuses only: a state subscription of its own would satisfy the
    # replay's --wait-for-subscriber before the monitor's (which the monitor creates only once it
    # sees the replay's publisher, to match its reliability).
    listener = Listener(ros_context, state_topic="/test_replay/unused")
    try:
        # deep queues: on a loaded machine the monitor may stall for a while, and every state
        # must get its status for the comparison
        # A name of its own, and a reliable subscription from the start: the test waits until
        # this monitor (not a lingering endpoint of the recording's) subscribes the states.
        name = unique_name("fresh_monitor")
        deep = [*ros_args(state_depth=5000, qos__depth=5000,
                          state_reliability="reliable"), "-r", f"__node:={name}"]
        with started("monitor", deep, tmp_path, tag="-fresh") as mon:
            graph = listener.node

            def monitor_ready() -> bool:  # its state subscription exists, its statuses reach us
                subs = graph.get_subscriptions_info_by_topic("/vehstab/state")
                pubs = graph.get_publishers_info_by_topic("/vehstab/stability")
                return any(i.node_name == name for i in subs) and \
                    any(i.node_name == name for i in pubs) and \
                    listener.status_sub.get_publisher_count() >= len(pubs)

            wait_for(monitor_ready, spin=listener.spin, timeout_s=60.0,
                     what="the fresh monitor's subscription and status publisher")
            # Half the recorded rate (200 states/s) leaves the monitor room on a loaded machine;
            # its hysteresis is keyed to the states' stamps, so the rate does not change levels.
            with started("replay", [str(recorded_run), "--rate", "0.5", "--wait-for-subscriber",
                                    "/vehstab/state", "--wait-timeout", "60"], tmp_path) as rep:
                # take the statuses while the replay runs (not only from the middleware's queue)
                wait_for(lambda: not rep.alive(), spin=listener.spin, timeout_s=120.0,
                         what="the end of the replay")
                assert rep.wait() == 0, rep.output
                output = rep.output
            assert "/vehstab/state" in output and "/vehstab/stability" not in output.split(
                "\n")[0]  # only the inputs are replayed
            wait_for(lambda: sum(s.level != STALE for s in listener.statuses) >= n_states,
                     spin=listener.spin, timeout_s=60.0,
                     what=lambda: f"{n_states} statuses (missing source sequences "
                                  f"{sorted(set(range(n_states)) - {s.source_sequence for s in listener.statuses if s.level != STALE})[:20]})")
            assert mon.stop() == 0
    finally:
        listener.close()
    replayed = [s.level for s in listener.statuses if s.level != STALE]
    names = {v: k for k, v in vars(StabilityStatus).items() if k.isupper() and isinstance(v, int)
             and not k.startswith("BOUNDARY")}
    print("recorded levels:", " -> ".join(names[lv] for lv in recorded))
    print("replayed levels:", " -> ".join(names[lv] for lv in runs(replayed)))
    assert runs(replayed) == recorded
    assert len(replayed) == n_states
    # one status per replayed state, in order
    assert [s.source_sequence for s in listener.statuses if s.level != STALE] == list(
        range(n_states))


def test_rate_remap_cut_and_clock(recorded_run, ros_context, tmp_path):
    """--start/--end cut the log, --rate 2 halves the recorded wall time, --remap moves the
    topic, --clock publishes the recorded time (monotonic, inside the cut)."""
    listener = Listener(ros_context, state_topic="/replayed/state")
    with open_log(recorded_run) as log:  # the cut starts 0.3 s into the states
        t0 = log.summary.start_time_ns
        first_state = next(log.messages(["/vehstab/state"])).log_time_ns
    start_s = (first_state - t0) / 1e9 + 0.3
    end_s, rate = start_s + 1.2, 2.0
    try:
        args = [str(recorded_run), "--remap", "/vehstab/state=/replayed/state", "--rate",
                str(rate), "--start", str(start_s), "--end", str(end_s), "--clock", "200",
                "--wait-for-subscriber", "/replayed/state"]
        with started("replay", args, tmp_path) as rep:
            wait_for(lambda: not rep.alive(), spin=listener.spin, timeout_s=60.0,
                     what="the end of the replay")
            assert rep.wait() == 0, rep.output
            output = rep.output
        with open_log(recorded_run) as log:
            lo, hi = t0 + round(start_s * 1e9), t0 + round(end_s * 1e9)
            expected = list(log.messages(["/vehstab/state"], lo, hi))
        assert len(expected) > 50
        wait_for(lambda: len(listener.states) >= len(expected), spin=listener.spin,
                 what="the replayed states")
        assert [s.sequence for s in listener.states] == [_sequence(m.data) for m in expected]
        took = float(output.rsplit(" in ", 1)[1].split(" s")[0])
        span = (expected[-1].log_time_ns - lo) / 1e9 / rate
        assert span - 0.02 <= took <= span + 2.0, (took, span)  # never early; late under load
        clock = listener.clock
        assert clock and all(b >= a for a, b in zip(clock, clock[1:]))
        assert lo - 10**8 <= clock[0] and clock[-1] <= hi
    finally:
        listener.close()


def test_loop_repeats_until_sigint(recorded_run, ros_context, tmp_path):
    """--loop over a 0.2 s cut: the same states come round again; SIGINT ends it with status 0."""
    listener = Listener(ros_context, state_topic="/looped/state")
    try:
        with open_log(recorded_run) as log:
            t0 = log.summary.start_time_ns
            first_state = next(log.messages(["/vehstab/state"])).log_time_ns
        start_s = (first_state - t0) / 1e9
        args = [str(recorded_run), "--loop", "--start", str(start_s), "--end",
                str(start_s + 0.2), "--remap", "/vehstab/state=/looped/state",
                "--wait-for-subscriber", "/looped/state"]
        with started("replay", args, tmp_path) as rep:
            seqs = lambda: [s.sequence for s in listener.states]  # noqa: E731
            wait_for(lambda: len(seqs()) > 0 and seqs().count(seqs()[0]) >= 3,
                     spin=listener.spin, what="three passes of the loop")
            assert rep.stop(signal.SIGINT) == 0, rep.output
        one_pass = seqs()[1:].index(seqs()[0]) + 1
        assert seqs()[:one_pass] == seqs()[one_pass:2 * one_pass]  # the same states again
    finally:
        listener.close()


@functools.lru_cache(maxsize=1)
def _typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    root = Path(__file__).resolve().parents[1] / "src/vehstab_msgs/msg/VehicleState.msg"
    store.register(get_types_from_msg(root.read_text(), "vehstab_msgs/msg/VehicleState"))
    return store


def _sequence(cdr: bytes) -> int:
    """VehicleState.sequence from its CDR bytes (rosbags: independent of the nodes)."""
    return _typestore().deserialize_cdr(cdr, "vehstab_msgs/msg/VehicleState").sequence


@pytest.mark.parametrize(("make", "expect"), [
    (lambda p: None, "no such log file"),
    (lambda p: p.write_bytes(b"\x00" * 100), "not an MCAP file"),
    (lambda p: p.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 50), "malformed MCAP"),
], ids=["missing", "not-mcap", "garbage-after-magic"])
def test_bad_files_are_one_line_errors(tmp_path, make, expect):
    path = tmp_path / "bad.mcap"
    make(path)
    with started("replay", [str(path)], tmp_path) as rep:
        assert rep.wait() == 2
        out = rep.output
    assert out.startswith("replay: error: ") and str(path) in out and expect in out, out
    assert "Traceback" not in out and len(out.strip().splitlines()) == 1


def test_truncated_recording_names_the_recovery(recorded_run, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recorded_run.read_bytes()[: recorded_run.stat().st_size // 2])
    with started("replay", [str(cut)], tmp_path) as rep:
        assert rep.wait() == 2
        out = rep.output
    assert "no MCAP footer" in out and "vehstab log recover" in out and "Traceback" not in out
