# The monitor on an Ackermann car (F1TENTH style: /drive and /odom; docs/integration.md):
#   ros2 run vehstab_ros monitor --ros-args --params-file docs/integration/ackermann.yaml
# The steering angle is the commanded drive.steering_angle: a command, not a measurement; the
# status reason says so.
/**/monitor:
  ros__parameters:
    inputs:
      profile: ackermann+odometry
      longitudinal_speed: {topic: /odom}
      # wheel odometry has no measured v_y: beta comes from it only until the estimator
      # exists (the reason says so); a small sigma widens the worst case accordingly
      sideslip_stddev: 0.01
