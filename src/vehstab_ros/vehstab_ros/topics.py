"""The nodes' topic names: relative, so that a namespace or a remapping moves them.

In the default namespace they are today's ``/vehstab/...`` (and ``/odom``, ``/imu``,
``/steering_angle`` for the simulator's car topics); ``--ros-args -r __ns:=/car1`` gives
``/car1/vehstab/...``, ``-r vehstab/state:=/x`` one topic elsewhere. ``/diagnostics`` and
``/clock`` stay absolute, as ROS's conventions have them (a namespaced node still reports to the
one diagnostics aggregator; remap them like any other name if needed).
"""
from __future__ import annotations

__all__ = ["STATE", "COMMAND", "STABILITY", "ROAD_FRICTION", "FRICTION_ESTIMATE", "ODOMETRY",
           "IMU", "STEERING", "DIAGNOSTICS", "CLOCK"]

STATE = "vehstab/state"
"""vehstab_msgs/VehicleState: simulator or estimator -> monitor."""
COMMAND = "vehstab/command"
"""vehstab_msgs/VehicleCommand into the simulator."""
STABILITY = "vehstab/stability"
"""vehstab_msgs/StabilityStatus out of the monitor."""
ROAD_FRICTION = "vehstab/road_friction"
"""std_msgs/Float64 into the simulator: the road's friction (NaN hands it back)."""
FRICTION_ESTIMATE = "vehstab/friction_estimate"
"""std_msgs/Float64 into the monitor (with ``use_friction_topic``): a friction estimate."""
ODOMETRY = "odom"
"""nav_msgs/Odometry out of the simulator (outputs car/both)."""
IMU = "imu"
"""sensor_msgs/Imu out of the simulator (outputs car/both)."""
STEERING = "steering_angle"
"""std_msgs/Float64 road wheel angle out of the simulator (outputs car/both)."""
DIAGNOSTICS = "/diagnostics"
"""diagnostic_msgs/DiagnosticArray (absolute: the aggregator's convention)."""
CLOCK = "/clock"
"""rosgraph_msgs/Clock (absolute: what use_sim_time listens to)."""
