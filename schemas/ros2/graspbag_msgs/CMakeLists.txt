cmake_minimum_required(VERSION 3.8)
project(graspbag_msgs)

# The .msg files in msg/ are copies of graspbag's schemas/msg/*.msg; a Rust test
# (schemas::msgs::tests) fails when they drift apart.

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Contact.msg"
  "msg/TactileProbe.msg"
  "msg/ControllerEvent.msg"
  "msg/ObjectDescription.msg"
  "msg/TrialEvent.msg"
  "msg/HandJoints.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()
