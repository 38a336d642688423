"""Read vehstab's stability status from a driver-assist node (docs/integration.md).

    python3 stability_listener.py [--ros-args -r /vehstab/stability:=/car1/vehstab/stability]
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from vehstab_msgs.msg import StabilityStatus

LEVELS = ("STABLE", "LOW_MARGIN", "SUBCRITICAL", "UNSTABLE", "INVALID", "STALE", "NOT_APPLICABLE")


class StabilityListener(Node):
    def __init__(self):
        super().__init__("stability_listener")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(StabilityStatus, "/vehstab/stability", self.on_status, qos)

    def on_status(self, msg: StabilityStatus) -> None:
        if msg.level in (StabilityStatus.UNSTABLE, StabilityStatus.LOW_MARGIN):
            self.get_logger().warning(f"{LEVELS[msg.level]}: {msg.reason}")  # act here
        else:
            self.get_logger().info(f"{LEVELS[msg.level]}, steering margin "
                                   f"{msg.steering_margin:.3f} rad")


def main():
    rclpy.init()
    try:
        rclpy.spin(StabilityListener())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # Ctrl-C or a shutdown from outside: a normal end


if __name__ == "__main__":
    main()
