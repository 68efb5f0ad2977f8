"""modquad_sim: structure dynamics, module actuator model, sensors, module faults,
disturbances, metrics, the simulator node and the bag tools.

The core modules (:mod:`.dynamics`, :mod:`.actuators`, :mod:`.sensors`, :mod:`.faults`,
:mod:`.disturbances`, :mod:`.simulation`, :mod:`.metrics`, :mod:`.errors`) use numpy only and
never import rclpy; :mod:`.bag_io` reads rosbag2 directories with ``rosbags``;
:mod:`.conversions`, :mod:`.simulator_node` and :mod:`.recorder` are the ROS boundary;
:mod:`.inspect_cli` is ``modquad-inspect``.
"""
