# rosidl build of the exo_msgs ROS package from exo_msgs_py/msg/*.msg.
# Driven by scripts/build_msgs.sh (build dir outside the source tree, installed into the venv).
cmake_minimum_required(VERSION 3.22)
project(exo_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

include("${CMAKE_CURRENT_LIST_DIR}/msg_package.cmake")

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
