# supple's one ROS 2 interface: build it with colcon in a workspace, source it, and
# `ros2 topic echo /policy/cmd` decodes what a supple pipeline publishes.
cmake_minimum_required(VERSION 3.8)
project(supple_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Impedance.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
