"""modquad_ctrl: reference trajectories, the hierarchical controller, allocation, the controller
node and the ROS-free closed loop.

Core (numpy, no rclpy): :mod:`.trajectories`, :mod:`.controller`, :mod:`.allocation` (W, pinv,
inverse kinematics), :mod:`.runner` and :mod:`.runner_cli` (``modquad-fly``). ROS boundary:
:mod:`.conversions`, :mod:`.controller_node`.
"""
