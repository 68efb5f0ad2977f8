<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modquad_msgs</name>
  <version>0.2.0</version>
  <description>Messages, services and actions of modquad: flight modules, planned flight
    structures, per-module actuator commands and the structure planning service.</description>
  <maintainer email="maintainers@modquad.dev">modquad maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <!-- CMakeLists.txt runs only these (the C and Python generators; no C++) -->
  <buildtool_depend>rosidl_cmake</buildtool_depend>
  <buildtool_depend>rosidl_generator_type_description</buildtool_depend>
  <buildtool_depend>rosidl_generator_c</buildtool_depend>
  <buildtool_depend>rosidl_typesupport_fastrtps_c</buildtool_depend>
  <buildtool_depend>rosidl_typesupport_introspection_c</buildtool_depend>
  <buildtool_depend>rosidl_typesupport_c</buildtool_depend>
  <buildtool_depend>rosidl_generator_py</buildtool_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
