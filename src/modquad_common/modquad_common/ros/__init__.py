"""The ROS boundary every modquad node shares (imports rclpy and the message packages).

:mod:`.node_main` (``spin_node``: main, signal handling, exit status), :mod:`.qos` (the QoS
profiles, the latched one included), :mod:`.parameters` (parameter descriptors),
:mod:`.throttle` (throttled warnings, also per key), :mod:`.messages` (stamp and message
builders used by more than one package), :mod:`.callback_guard` (``GuardedNode``: no callback
raises out of the executor).
"""
