#!/usr/bin/env python3
"""The transport floor of bench/nodes.py's latency runs: a node that answers without assessing.

It runs like the installed monitor (``vehstab_ros.runner.run_node``: the same executor, the
garbage collector frozen after start-up) and uses the control-loop QoS at the bench's depth, on
the monitor's topics in its namespace. It answers each VehicleState on ``vehstab/state`` with a
StabilityStatus carrying its ``source_sequence``, and each Imu on ``imu`` (the odometry+imu
profile's trigger) with one carrying its ``source_stamp``. It also subscribes to ``odom``,
``steering_angle`` and ``friction``, so the input-layer runs deliver the same four topics as
to the monitor. What the monitor's latency has above this node's is what the monitor adds:
its input layer, its assessment and its status message. The rest is DDS, the executor and
the machine.

    python bench/_floor_node.py DEPTH --ros-args -r __ns:=/ns
"""
from __future__ import annotations

import sys

from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from vehstab_msgs.msg import StabilityStatus, VehicleState
from vehstab_ros.qos import control_loop_qos
from vehstab_ros.runner import run_node


class FloorNode(Node):
    """Answers every trigger at once with a refilled StabilityStatus (level STABLE)."""

    def __init__(self, depth: int, context=None) -> None:
        super().__init__("floor", context=context)
        qos = control_loop_qos("reliable", depth)
        self._pub = self.create_publisher(StabilityStatus, "vehstab/stability", qos)
        self._status = StabilityStatus(level=StabilityStatus.STABLE)
        self.create_subscription(VehicleState, "vehstab/state", self._on_state, qos)
        self.create_subscription(Imu, "imu", self._on_imu, qos)
        for msg_type, topic in ((Odometry, "odom"), (Float64, "steering_angle"),
                                (Float64, "friction")):
            self.create_subscription(msg_type, topic, lambda msg: None, qos)

    def _on_state(self, msg: VehicleState) -> None:
        self._status.header = msg.header
        self._status.source_sequence = msg.sequence
        self._pub.publish(self._status)

    def _on_imu(self, msg: Imu) -> None:
        self._status.header = msg.header
        self._status.source_stamp = msg.header.stamp
        self._pub.publish(self._status)


if __name__ == "__main__":
    depth = int(sys.argv[1])
    sys.exit(run_node(lambda context: FloorNode(depth, context), sys.argv, "floor"))
