<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modquad_opt</name>
  <version>0.2.0</version>
  <description>Flight-structure planning for modular quadrotors: structure model (assembly incidence matrix to module positions, mass properties), fitness, genetic and exhaustive optimizers, the planner node and the modquad-plan CLI.</description>
  <maintainer email="maintainers@modquad.dev">modquad maintainers</maintainer>
  <license>MIT</license>

  <depend>rclpy</depend>
  <depend>modquad_msgs</depend>
  <depend>modquad_common</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>std_srvs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- plots of modquad-plan (imported only when plotting) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- BLAS thread limit while optimizing -->
  <exec_depend>python3-threadpoolctl</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- scipy.stats in the operator tests (the core no longer uses scipy) -->
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
