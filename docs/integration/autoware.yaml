# The monitor on Autoware's topics (docs/integration.md):
#   ros2 run vehstab_ros monitor --ros-args --params-file docs/integration/autoware.yaml
# The profile's topics are Autoware's defaults; override any input key here if yours differ.
/**/monitor:
  ros__parameters:
    inputs:
      profile: autoware
      # base_link is at the rear axle: x_cg defaults to the preset's l_r; set it if the
      # centre of gravity of your car is elsewhere
      # cg_offset_x: 1.56
      # the IMU's position relative to the centre of gravity and its roll (mounting + bank)
      imu_offset_x: 0.0
      imu_offset_y: 0.0
      imu_roll_angle: 0.0
