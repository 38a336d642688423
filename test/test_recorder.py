"""The installed recorder over real DDS: QoS matching, no loss at 1 kHz, signals, kill -9, errors.

The recorder runs as a subprocess (``install/vehstab_ros/lib/vehstab_ros/recorder``); the test
publishes from its own node and follows the recorder's progress on ``/diagnostics`` (status
``recorder: recording``: ``received <topic>``, ``flushed_messages``), so every wait is on a condition.
The files are read back with the project's reader and with ``rosbags`` (independent).

Worst-case loss after ``kill -9`` (``test_kill_9_leaves_a_recoverable_file``): the messages
received since the last flushed chunk, at most ``flush_interval_s + flush_check_period_s`` of
them in time; the same property of the writer alone is tested without ROS in
``src/vehstab_core/test/test_mcap_log.py::test_kill_9_loses_at_most_the_unflushed_chunk``.
"""
from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from vehstab_core.logs.errors import LogTruncatedError  # noqa: E402
from vehstab_core.logs.reader import StreamingLogReader, open_log, recover_log  # noqa: E402
from vehstab_msgs.msg import StabilityStatus, VehicleState  # noqa: E402

from log_nodes import ProbeNode, matched_with, paced, ros_args, started, unique_name, wait_for  # noqa: E402

STATE_TOPIC = "/vehstab/state"
STATUS_TOPIC = "/vehstab/stability"


class Probe(ProbeNode):
    """The test's node: publishers, and the recorder's status from /diagnostics."""

    def __init__(self, context, reliability=ReliabilityPolicy.RELIABLE, depth: int = 1000) -> None:
        super().__init__("test_recorder_probe", context)
        qos = QoSProfile(depth=depth, reliability=reliability)
        self.state_pub = self.node.create_publisher(VehicleState, STATE_TOPIC, qos)
        self.status_pub = self.node.create_publisher(StabilityStatus, STATUS_TOPIC, qos)

    def received(self, topic: str) -> int:
        return int(self.recorder.get(f"received {topic}", "-1"))

    def publish_state(self, i: int) -> None:
        msg = VehicleState(sequence=i, longitudinal_speed=20.0, steering_angle=1e-5 * i)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.state_pub.publish(msg)

    def publish_status(self, i: int) -> None:
        msg = StabilityStatus(sequence=i, source_sequence=i, level=i % 4)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.status_pub.publish(msg)


@pytest.fixture
def probe(ros_context):
    with Probe(ros_context) as p:
        yield p


def recorder_args(out: Path, **extra) -> list[str]:
    """The recorder's arguments, with a node name of its own (see ``log_nodes.unique_name``)."""
    return [*ros_args(output_dir=str(out), diagnostics_period_s=0.2, **extra),
            "-r", f"__node:={unique_name('recorder')}"]


def node_name(args: list[str]) -> str:
    return next(a.split(":=", 1)[1] for a in args if a.startswith("__node:="))


def recording(probe: Probe, args: list[str], topic: str = STATE_TOPIC) -> bool:
    """True once this test's recorder (not a lingering one) is matched on ``topic``."""
    pub = probe.state_pub if topic == STATE_TOPIC else probe.status_pub
    return matched_with(pub, probe.node, topic, node_name(args))


def sequences(path: Path, topic: str) -> list[int]:
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:  # (rosbags reads every connection when given none)
            return []
        return [reader.deserialize(raw, c.msgtype).sequence
                for c, _, raw in reader.messages(connections=conns)]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nothing_lost_at_1khz_and_a_signal_finishes_the_file(probe, tmp_path, sig):
    """3000 states and 3000 statuses at 1 kHz each (reliable): all recorded, in order; the
    signal gives exit status 0 and a finished file that rosbags reads with the right types."""
    out = tmp_path / "logs"
    n = 3000
    args = recorder_args(out)
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: recording(probe, args) and recording(probe, args, STATUS_TOPIC),
                 spin=probe.spin, what="the recorder's subscriptions")
        for i in paced(1000.0, n):
            probe.publish_state(i)
            probe.publish_status(i)
        wait_for(lambda: probe.received(STATE_TOPIC) >= n and probe.received(STATUS_TOPIC) >= n,
                 spin=probe.spin, what=f"{n} messages per topic at the recorder")
        code = rec.stop(sig)
        output = rec.output
    assert code == 0, output
    (path,) = sorted(out.glob("vehstab_*.mcap"))
    assert f"recorder: wrote {path}" in output
    with open_log(path) as log:  # finished: summary and footer present
        s = log.summary
        assert s.topics[STATE_TOPIC].message_count == n
        assert s.topics[STATUS_TOPIC].message_count == n
        assert s.metadata["vehstab"]["preset"] == "vehicle"
        assert len(s.metadata["vehstab"]["region_hash"]) == 64
        assert s.topics[STATE_TOPIC].qos_profiles[0].reliability == "reliable"
        assert s.chunk_count >= 1
    assert sequences(path, STATE_TOPIC) == list(range(n))
    assert sequences(path, STATUS_TOPIC) == list(range(n))
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
    assert types[STATE_TOPIC] == "vehstab_msgs/msg/VehicleState"
    assert types[STATUS_TOPIC] == "vehstab_msgs/msg/StabilityStatus"
    assert types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"  # its own status


def test_best_effort_publisher_is_recorded_with_its_qos(ros_context, tmp_path):
    """A best-effort publisher (which a reliable subscription would never match) is recorded;
    the channel says best_effort. Publishers appearing after the recorder are picked up."""
    out = tmp_path / "logs"
    args = recorder_args(out)
    name = node_name(args)
    with started("recorder", args, tmp_path) as rec:
        probe = Probe(ros_context, reliability=ReliabilityPolicy.BEST_EFFORT)

        def subscribed_best_effort() -> bool:  # this recorder's, in the graph, and matched
            return any(i.node_name == name and i.qos_profile.reliability ==
                       ReliabilityPolicy.BEST_EFFORT
                       for i in probe.node.get_subscriptions_info_by_topic(STATE_TOPIC)) and \
                probe.state_pub.get_subscription_count() >= 1

        try:
            wait_for(subscribed_best_effort, spin=probe.spin,
                     what="the recorder's best-effort subscription")
            n = 500
            for i in paced(500.0, n):
                probe.publish_state(i)
            wait_for(lambda: probe.received(STATE_TOPIC) >= 1, spin=probe.spin,
                     what="states at the recorder")
            # Best effort on one host loses nothing unless overloaded; wait for all, bounded.
            try:
                wait_for(lambda: probe.received(STATE_TOPIC) >= n, timeout_s=5.0,
                         spin=probe.spin)
            except AssertionError:
                pass
        finally:
            probe.close()
        assert rec.stop() == 0
    (path,) = sorted(out.glob("vehstab_*.mcap"))
    with open_log(path) as log:
        info = log.summary.topics[STATE_TOPIC]
    assert info.qos_profiles and {q.reliability for q in info.qos_profiles} == {"best_effort"}
    seqs = sequences(path, STATE_TOPIC)
    assert seqs == sorted(seqs) and len(seqs) >= 0.9 * n, len(seqs)


def test_a_later_best_effort_publisher_switches_the_subscription(probe, ros_context, tmp_path):
    """Reliable publisher first (reliable subscription), then a best-effort one appears: the
    recorder re-subscribes best effort and records both publishers' messages."""
    out = tmp_path / "logs"
    args = recorder_args(out, discovery_period_s=0.1)
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: recording(probe, args), spin=probe.spin)
        late = Probe(ros_context, reliability=ReliabilityPolicy.BEST_EFFORT)
        try:
            wait_for(lambda: late.state_pub.get_subscription_count() >= 1, spin=probe.spin,
                     what="the re-subscription that matches the best-effort publisher")
            wait_for(lambda: "resubscribing with best_effort" in rec.output, spin=probe.spin)
            # both publishers are matched by the new subscription: messages from each arrive
            for i in paced(200.0, 200):
                probe.publish_state(i)
                late.publish_state(10_000 + i)
            wait_for(lambda: probe.received(STATE_TOPIC) >= 300, spin=probe.spin,
                     what="states from both publishers")
        finally:
            late.close()
        assert rec.stop() == 0
    (path,) = sorted(out.glob("vehstab_*.mcap"))
    seqs = sequences(path, STATE_TOPIC)
    assert any(s < 10_000 for s in seqs) and any(s >= 10_000 for s in seqs)


def test_split_by_duration_gives_timestamped_self_contained_files(probe, tmp_path):
    out = tmp_path / "logs"
    args = recorder_args(out, max_file_duration_s=0.5, file_prefix="split")
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: recording(probe, args), spin=probe.spin)
        for i in paced(400.0, 800):  # 2 s
            probe.publish_state(i)
        wait_for(lambda: probe.received(STATE_TOPIC) >= 800, spin=probe.spin)
        assert rec.stop() == 0
    paths = sorted(out.glob("split_*Z_*.mcap"))
    assert len(paths) >= 3
    seqs: list[int] = []
    for p in paths:
        with open_log(p) as log:
            assert log.summary.duration_s < 0.5 + 0.05
            assert "vehstab" in log.summary.metadata
        seqs += sequences(p, STATE_TOPIC)
    assert seqs == list(range(800))


def test_kill_9_leaves_a_recoverable_file(probe, tmp_path):
    """SIGKILL mid-run at 1 kHz: the unfinished file is read with the streaming reader and
    recovered; what is lost is the tail received after the last flush, at most
    flush_interval_s + flush_check_period_s (0.2 + 0.05 s here) of messages."""
    out = tmp_path / "logs"
    flush, check = 0.2, 0.05
    args = recorder_args(out, flush_interval_s=flush,
                         flush_check_period_s=check)
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: recording(probe, args), spin=probe.spin)
        published = 0
        for i in paced(1000.0, 1500):
            probe.publish_state(i)
            published += 1
        # Let the recorder take in what was sent and report a flush past the middle, then kill
        # it while the stream goes on.
        wait_for(lambda: int(probe.recorder.get("flushed_messages", "0")) >= 1000,
                 spin=probe.spin, what="a flush of the first 1000 states")
        for i in paced(1000.0, 300):
            probe.publish_state(published + i)
        kill_ns = time.time_ns()
        assert rec.stop(signal.SIGKILL) == -signal.SIGKILL
    (path,) = sorted(out.glob("vehstab_*.mcap"))
    with pytest.raises(LogTruncatedError, match="no MCAP footer"):
        open_log(path)
    stream = StreamingLogReader(path)
    got = [(m.log_time_ns, m.data) for m in stream.messages() if m.topic == STATE_TOPIC]
    assert not stream.result.complete and stream.result.chunk_count >= 2
    assert len(got) >= 1000
    result = recover_log(path, tmp_path / "recovered.mcap")
    assert result.success and not result.source_complete
    seqs = sequences(result.destination, STATE_TOPIC)
    assert seqs == list(range(len(seqs)))  # a prefix: only the newest messages are lost
    lost_s = (kill_ns - got[-1][0]) / 1e9
    print(f"kill -9: {len(got)} of {published + 300} states recovered, the last one {lost_s:.3f} s "
          "before the kill")
    # The bound, plus scheduling slack on a shared 2-core machine.
    assert lost_s <= flush + check + 0.25, lost_s


def test_unwritable_directory_is_an_error_on_diagnostics_not_a_crash(probe, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    args = recorder_args(blocker / "logs", retry_period_s=0.2)
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: probe.recorder_level == 2, spin=probe.spin, what="ERROR from the recorder")
        assert "not recording" in probe.recorder["_message"]
        assert str(blocker / "logs") in probe.recorder["_message"]
        first = probe.recorder["_message"]
        # Several retries later it is still up and still says so, and logged the error once.
        wait_for(lambda: probe.received("/diagnostics") >= 5, spin=probe.spin,
                 what="the recorder's own diagnostics, five times")
        assert rec.alive() and probe.recorder_level == 2 and probe.recorder["_message"] == first
        assert rec.stop() == 0
        output = rec.output
    assert output.count("cannot record") == 1, output
    assert "[ERROR]" in output and "Traceback" not in output


@pytest.fixture
def tiny_disk(tmp_path):
    """A 160 KiB tmpfs: a real full disk (needs mount privileges; skipped otherwise)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({done.stderr.strip()})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_is_an_error_on_diagnostics_and_the_data_before_it_is_kept(probe, tmp_path,
                                                                             tiny_disk):
    args = recorder_args(tiny_disk, retry_period_s=0.5, compression="none",
                         chunk_size_bytes=8192)
    with started("recorder", args, tmp_path) as rec:
        wait_for(lambda: recording(probe, args), spin=probe.spin)
        i = 0
        deadline = time.monotonic() + 30.0
        while probe.recorder_level != 2 and time.monotonic() < deadline:
            for j in paced(1000.0, 100):
                probe.publish_state(i + j)
            i += 100
            probe.spin(0.0)
        assert probe.recorder_level == 2, f"no ERROR after {i} states: {probe.recorder}"
        assert "disk full" in probe.recorder["_message"]
        wait_for(lambda: int(probe.recorder.get("dropped", "0")) > 0, spin=probe.spin)
        assert rec.alive()
        assert rec.stop() == 0
        output = rec.output
    assert "disk full" in output and "Traceback" not in output
    files = sorted(tiny_disk.glob("vehstab_*.mcap"))
    assert files, "the file written before the disk filled up is gone"
    kept = sum(1 for _ in StreamingLogReader(files[0]).messages())
    assert kept > 0


def test_bad_parameter_is_refused_with_status_2(tmp_path):
    with started("recorder", ros_args(topics=["not a name!"]), tmp_path) as rec:
        assert rec.wait() == 2
        assert "parameter topics" in rec.output and "Traceback" not in rec.output
    with started("recorder", ["stray"], tmp_path, tag="2") as rec:
        assert rec.wait() == 2
        assert "unexpected arguments" in rec.output
