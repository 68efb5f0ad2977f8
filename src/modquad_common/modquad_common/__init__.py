"""modquad_common: the root of the dependency chain msgs <- common <- opt <- sim <- ctrl.

Pure part (numpy only, never imports rclpy): :mod:`.geometry` (gravity, skew/vee, quaternions,
the module force model), :mod:`.errors` (the base error), :mod:`.stamps` (integer-ns time),
:mod:`.rates` (physics/control rate check), :mod:`.cli_types` (argparse types). ROS part:
:mod:`.ros` (spin/main, QoS, parameter descriptors, throttled warnings, message builders).
"""
