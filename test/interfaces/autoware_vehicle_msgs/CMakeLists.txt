cmake_minimum_required(VERSION 3.21)
project(autoware_vehicle_msgs)
# Test-only stand-in (test/interfaces/README.md): never install it beside a real autoware_vehicle_msgs.

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VelocityReport.msg"
  "msg/SteeringReport.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The PyPI wheels' include directories: vehstab_msgs' work-around, shared (the file says why).
include("${CMAKE_CURRENT_LIST_DIR}/../../../src/vehstab_msgs/cmake/wheel_include_dirs.cmake")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
