"""modquad_ctrl: reference trajectories, the hierarchical controller, allocation and the
controller node (depends on modquad_common and modquad_msgs only).

Core (numpy, no rclpy): :mod:`.trajectories`, :mod:`.controller`, :mod:`.allocation` (the
:class:`~.allocation.Allocator` contract, min-norm allocation, inverse kinematics),
:mod:`.thrust_limited` (the thrust-limited method), :mod:`.allocators` (the table of methods),
:mod:`.fault_tolerant` (allocation over the usable modules). ROS boundary: :mod:`.conversions`,
:mod:`.controller_node`. The closed loop ``modquad-fly`` is in modquad_bringup.
"""
