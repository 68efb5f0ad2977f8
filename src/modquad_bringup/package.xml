<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modquad_bringup</name>
  <version>0.2.0</version>
  <description>The one modquad package that knows planner, simulator and controller together: the ROS-free closed loop (modquad-fly), the paper's evaluation (ros2_ws/reproduce.sh), launch/flight.launch.py and the control.yaml shared by simulator and controller.</description>
  <maintainer email="maintainers@modquad.dev">modquad maintainers</maintainer>
  <license>MIT</license>

  <depend>modquad_msgs</depend>
  <depend>modquad_common</depend>
  <depend>modquad_opt</depend>
  <depend>modquad_sim</depend>
  <depend>modquad_ctrl</depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- the plots of modquad-fly and the evaluation figures -->
  <exec_depend>python3-matplotlib</exec_depend>

  <!-- launch/flight.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
