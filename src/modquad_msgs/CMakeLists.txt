cmake_minimum_required(VERSION 3.16)
project(modquad_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_cmake REQUIRED)
# The generators of rosidl_default_generators minus the C++ ones: every user of these interfaces
# is Python (rclpy takes the C type support; rmw_fastrtps_cpp serialises through its fastrtps_c
# implementation), so the C++ headers and the four C++ type-support libraries would be built for
# nothing. Each generator registers itself as an extension of rosidl_generate_interfaces when it
# is found, in dependency order.
find_package(rosidl_generator_type_description REQUIRED)
find_package(rosidl_generator_c REQUIRED)
find_package(rosidl_typesupport_fastrtps_c REQUIRED)
find_package(rosidl_typesupport_introspection_c REQUIRED)
find_package(rosidl_typesupport_c REQUIRED)
find_package(rosidl_generator_py REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)
# The dependencies' CMake configs find their own C++ generators, which register as extensions
# too: drop those again (ament_execute_extensions runs this list).
list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces
  EXCLUDE REGEX "^rosidl_(generator|typesupport|typesupport_[a-z]+)_cpp:")

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Module.msg"
  "msg/FlightStructure.msg"
  "msg/ModuleCommandArray.msg"
  "msg/ParetoPoint.msg"
  "msg/DockingStep.msg"
  "msg/ModuleStateArray.msg"
  "srv/PlanStructure.srv"
  "srv/InjectFault.srv"
  "action/PlanStructure.action"
  DEPENDENCIES std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
