"""modquad_sim: structure dynamics, module actuator model, sensors and the simulator node.

The core modules (:mod:`.dynamics`, :mod:`.actuators`, :mod:`.sensors`, :mod:`.simulation`,
:mod:`.errors`) use numpy only and never import rclpy; :mod:`.conversions` and
:mod:`.simulator_node` are the ROS boundary.
"""
