<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modquad_common</name>
  <version>0.2.0</version>
  <description>
    The root of the modquad dependency chain msgs &lt;- common &lt;- {opt, sim, ctrl} &lt;- bringup:
    the shared vehicle model (modules and their mass model, the shipped inventories, flight
    structures: AIM, cells, positions, J_S, the allocation matrix W; module health; the body
    state), geometry and physics constants, the model's errors, plausible ranges and the bounded
    file reader (pure, no rclpy), and the ROS boundary every node shares (spin/main with signal
    handling, QoS profiles, parameter descriptors, throttled warnings, stamp conversions, the
    structure message conversion, shared message builders).
  </description>
  <maintainer email="maintainers@modquad.dev">modquad maintainers</maintainer>
  <license>MIT</license>

  <depend>rclpy</depend>
  <depend>modquad_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>python3-numpy</exec_depend>
  <!-- the bounded reader of inventory and structure files -->
  <exec_depend>python3-yaml</exec_depend>
  <!-- one BLAS thread per node process -->
  <exec_depend>python3-threadpoolctl</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
