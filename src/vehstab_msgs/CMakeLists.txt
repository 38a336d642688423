cmake_minimum_required(VERSION 3.21)
project(vehstab_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VehicleState.msg"
  "msg/VehicleCommand.msg"
  "msg/StabilityStatus.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The PyPI wheels' include directories (the file says why; README, "How the build works").
include("${CMAKE_CURRENT_LIST_DIR}/cmake/wheel_include_dirs.cmake")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
