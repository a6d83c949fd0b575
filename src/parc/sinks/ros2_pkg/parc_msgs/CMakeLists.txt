cmake_minimum_required(VERSION 3.8)
project(parc_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GoalProbability.msg"
  "msg/ActionProbability.msg"
  "msg/GoalBelief.msg"
  "msg/NextAction.msg"
  "msg/Activity.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
