"""The vehstab nodes with a preset, for users with a ROS 2 distribution (``ros2 launch``).

    ros2 launch vehstab_ros vehstab.launch.py                      # preset "vehicle"
    ros2 launch vehstab_ros vehstab.launch.py preset:=paper_as_printed
    ros2 launch vehstab_ros vehstab.launch.py scenario:=stack      # the integration path
    ros2 launch vehstab_ros vehstab.launch.py namespace:=/car1     # /car1/vehstab/...

``scenario`` as ``bringup.scenario``: ``vehicle_state`` runs simulator -> VehicleState ->
monitor -> recorder; ``stack`` runs what a car's stack would: the simulator publishes what a car
publishes (Odometry + Imu + steering on ``odom``, ``imu``, ``steering_angle``), the estimator
reads them (its default profile ``odometry+imu``) and publishes VehicleState with the estimated
beta on ``vehstab/state``, the monitor assesses it and the recorder records it all. Every node
reads ``share/vehstab_ros/config/<preset>.yaml``; topics are relative, so ``namespace`` moves
the whole set. The same graphs run without ``launch`` as ``ros2 run vehstab_ros bringup``
(``-p scenario:=stack``), which is what this workspace's demo uses: the ``launch``
package has no PyPI wheel, so this file is checked structurally here (every executable and
parameter it names exists: src/vehstab_ros/test/test_node_parts.py).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

NODES = {
    "vehicle_state": ("simulator", "monitor", "recorder"),
    "stack": ("simulator", "estimator", "monitor", "recorder"),
}
"""Executables started per scenario; the recorder writes ``out/vehstab_<UTC>_<NNNN>.mcap`` in
the working directory (the recorder's ``output_dir``; docs/logs.md)."""

SCENARIO_PARAMETERS = {
    "vehicle_state": {},
    "stack": {
        "simulator": {"outputs": "car"},
        "recorder": {"topics": ["vehstab/command", "vehstab/state", "vehstab/stability",
                                "/diagnostics", "odom", "imu", "steering_angle"]},
    },
}
"""Parameters a scenario sets beyond the preset file, per executable (the names it declares,
without the node's name)."""


def _nodes(scenario: str, params, preset, namespace) -> list:
    """The scenario's nodes, started only when the ``scenario`` argument names it."""
    chosen = IfCondition(PythonExpression(["'", LaunchConfiguration("scenario"), "' == '",
                                           scenario, "'"]))
    extra = SCENARIO_PARAMETERS[scenario]
    return [Node(package="vehstab_ros", executable=name, name=name, namespace=namespace,
                 output="screen", condition=chosen,
                 parameters=[params, {"preset": preset, **extra.get(name, {})}])
            for name in NODES[scenario]]


def generate_launch_description() -> LaunchDescription:
    preset = LaunchConfiguration("preset")
    namespace = LaunchConfiguration("namespace")
    params = PathJoinSubstitution([FindPackageShare("vehstab_ros"), "config",
                                   [preset, ".yaml"]])
    return LaunchDescription([
        DeclareLaunchArgument("preset", default_value="vehicle",
                              description="installed preset (share/vehstab_ros/config/<preset>.yaml)"),
        DeclareLaunchArgument("scenario", default_value="vehicle_state",
                              choices=list(NODES),
                              description="vehicle_state: simulator -> monitor; stack: simulator "
                                          "car topics -> estimator -> monitor (as bringup.scenario)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of every node (their topics are relative)"),
        *[node for scenario in NODES for node in _nodes(scenario, params, preset, namespace)],
    ])
