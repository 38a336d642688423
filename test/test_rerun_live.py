"""The live rerun path over real DDS: the bridge node streams the converter's views to a sink.

A viewer cannot be assumed here, so the sink is an ``.rrd`` file (the same ``RecordingStream``
path as a gRPC viewer, minus the socket), read back with rerun's own reader.
"""
from __future__ import annotations

import signal
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from vehstab_msgs.msg import StabilityStatus, VehicleCommand, VehicleState  # noqa: E402

from vehstab_ros import paths  # noqa: E402
from vehstab_ros.rerun_bridge import RerunBridge  # noqa: E402

from log_helpers import rrd_contents  # noqa: E402
from log_nodes import paced, ros_args, started, wait_for  # noqa: E402


STAMP0_S = 1000
"""Stamps of the talker's samples: STAMP0_S + i * 10 ms."""


def time_line_ns(path: Path, entity: str) -> list[int]:
    """The ``time`` line of one entity's rows [ns since the first sample]."""
    values: list[int] = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            values += batch.column(batch.schema.get_field_index("time")).cast(
                "int64").to_pylist()
    return values


def rrd_rows(path: Path) -> tuple[dict[str, int], set[str]]:
    rrd = rrd_contents(path)
    assert rrd.recordings == 1 and rrd.blueprints == 1
    return rrd.rows, rrd.static


class Talker:
    def __init__(self, context, namespace: str = "") -> None:
        """Publishes on vehstab/... relative to ``namespace`` (the bridge's topics)."""
        self.node = Node("test_rerun_talker", context=context, namespace=namespace)
        qos = QoSProfile(depth=200)
        self.state = self.node.create_publisher(VehicleState, "vehstab/state", qos)
        self.status = self.node.create_publisher(StabilityStatus, "vehstab/stability", qos)
        self.command = self.node.create_publisher(VehicleCommand, "vehstab/command", qos)

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in (self.state, self.status,
                                                              self.command))

    def send(self, i: int) -> None:
        """Sample ``i``, stamped i * 10 ms (the status with its state's stamp)."""
        d = 1e-4 * i
        stamp = Time(sec=STAMP0_S + i // 100, nanosec=(i % 100) * 10_000_000)
        self.command.publish(VehicleCommand(header=Header(stamp=stamp), steering_angle=d,
                                            longitudinal_speed=20.0))
        self.state.publish(VehicleState(header=Header(stamp=stamp), sequence=i,
                                        sideslip_angle=-0.2 * d, yaw_rate=2 * d,
                                        steering_angle=d, longitudinal_speed=20.0,
                                        friction_coefficient=0.3))
        self.status.publish(StabilityStatus(header=Header(stamp=stamp), source_stamp=stamp,
                                            sequence=i, source_sequence=i,
                                            level=0 if i < 50 else 1, reason="test",
                                            steering_margin=0.03 - d, speed_margin=2.0,
                                            basin_distance=0.1))


def test_bridge_streams_the_views_with_region_overlays(ros_context, tmp_path):
    save = tmp_path / "live.rrd"
    region = paths.regions_directory() / "vehicle.vsr"
    overrides = [Parameter("save", value=str(save)),
                 Parameter("max_rate_hz", value=0.0)]
    if region.is_file():
        overrides.append(Parameter("region_file", value=str(region)))
    bridge = RerunBridge(context=ros_context, parameter_overrides=overrides)
    talker = Talker(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(bridge)
    executor.add_node(talker.node)
    n = 100
    try:
        wait_for(talker.matched, spin=lambda s: executor.spin_once(timeout_sec=s),
                 what="the bridge's subscriptions")
        for i in paced(100.0, n):
            talker.send(i)
            executor.spin_once(timeout_sec=0.0)
        view = bridge.view
        wait_for(lambda: all(v >= n for v in view._received.values()),
                 spin=lambda s: executor.spin_once(timeout_sec=s), what=f"{n} samples each")
        summary = bridge.close()
    finally:
        executor.shutdown()
        bridge.destroy_node()
        talker.node.destroy_node()
    assert summary.received == {"state": n, "command": n, "status": n}
    rows, static = rrd_rows(save)
    assert rows == summary.rows
    for path in ("/signals/sideslip_angle", "/signals/longitudinal_speed",
                 "/command/steering_angle", "/phase_plane/state", "/region/plane/operating_point",
                 "/margins/steering_margin", "/margins/basin_distance", "/stability/level"):
        assert rows[path] == n, path
    assert rows["/stability/log"] == 2  # STABLE, then LOW_MARGIN
    # on the stamps, not the receipt times: exactly 10 ms apart however the samples arrived
    for path in ("/signals/steering_angle", "/command/steering_angle", "/stability/level"):
        assert time_line_ns(save, path) == [10_000_000 * i for i in range(n)], path
    if region.is_file():
        assert rows["/phase_plane/equilibria"] >= 4  # every 0.2 s of the 1 s stream
        assert any(p.startswith("/region/plane/boundary/") for p in static)


def test_installed_bridge_finishes_the_file_on_sigint(ros_context, tmp_path):
    save = tmp_path / "bridge.rrd"
    with started("rerun_bridge", ros_args(save=str(save)),
                 tmp_path) as proc:
        talker = Talker(ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(talker.node)
        try:
            wait_for(talker.matched, spin=lambda s: executor.spin_once(timeout_sec=s),
                     what="the bridge's subscriptions")
            for i in paced(100.0, 50):
                talker.send(i)
        finally:
            executor.shutdown()
            talker.node.destroy_node()
        assert proc.stop(signal.SIGINT) == 0, proc.output
        output = proc.output
    assert f"wrote {save}" in output
    rows, _ = rrd_rows(save)
    assert 0 < rows.get("/signals/yaw_rate", 0) <= 50, output


def test_bridge_without_a_sink_is_refused(tmp_path):
    with started("rerun_bridge", [], tmp_path) as proc:
        assert proc.wait() == 2
        assert "needs a sink" in proc.output and "Traceback" not in proc.output
