# The monitor on a robot with nav_msgs/Odometry and sensor_msgs/Imu (docs/integration.md):
#   ros2 run vehstab_ros monitor --ros-args --params-file docs/integration/odometry_imu.yaml
/**/monitor:
  ros__parameters:
    inputs:
      profile: odometry+imu
      longitudinal_speed: {topic: /odometry/filtered}
      lateral_velocity: {topic: /odometry/filtered}
      yaw_rate: {topic: /imu/data, timeout: 0.1}
      lateral_acceleration: {topic: /imu/data}
      longitudinal_acceleration: {topic: /imu/data}   # a_x (for the estimator; not pitch-corrected)
      # the steering angle as the hand-wheel joint of a JointState, steering ratio 15.8
      steering_angle:
        topic: /joint_states
        type: sensor_msgs/msg/JointState
        field: position[0]
        stamp: header.stamp
        ratio: 15.8
      imu_offset_x: 0.35
