# The one control rate of modquad, shared by simulator_node and controller_node (DESIGN.md
# "Time and lockstep"). The wildcard node name lets both load this file:
#   --ros-args --params-file share/modquad_bringup/config/control.yaml
/**:
  ros__parameters:
    # Hz: rate of /odom, /module_commands and the controller's loop (the paper's modules fly
    # their outer loop at 100 Hz). The simulator's physics_rate must be a multiple of it.
    control_rate: 100.0
