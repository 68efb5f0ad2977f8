<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modquad_sim</name>
  <version>0.2.0</version>
  <description>Simulation of modular quadrotor structures: structure dynamics, module actuator model, tracking metrics, the simulator node, the bag recorder and the modquad-inspect bag inspection CLI.</description>
  <maintainer email="maintainers@modquad.dev">modquad maintainers</maintainer>
  <license>MIT</license>

  <depend>rclpy</depend>
  <depend>modquad_msgs</depend>
  <depend>modquad_common</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>std_srvs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <!-- optional: world -> structure TF is published only when tf2_msgs is importable -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- the recorder records /diagnostics (diagnostic_msgs/DiagnosticArray) by default -->
  <exec_depend>diagnostic_msgs</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (pure-Python rosbag2 reader/writer, PyPI) has no rosdep key:
       pip install rosbags==0.11.9 (README, "On a ROS 2 Jazzy install") -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the actuator tests check the lag model against scipy's solve_ivp -->
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
