cmake_minimum_required(VERSION 3.16)
project(modquad_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Module.msg"
  "msg/FlightStructure.msg"
  "msg/ModuleCommandArray.msg"
  "msg/ModuleStateArray.msg"
  "srv/PlanStructure.srv"
  "srv/InjectFault.srv"
  "action/PlanStructure.action"
  DEPENDENCIES std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
