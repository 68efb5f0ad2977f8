# Parameters of modquad_ctrl's controller_node (declared with descriptors and ranges in
# controller_node.py). The control rate comes from control.yaml, shared with the simulator:
#   ros2 run modquad_ctrl controller_node --ros-args \
#     --params-file share/modquad_sim/config/control.yaml \
#     --params-file share/modquad_ctrl/config/controller.yaml
controller_node:
  ros__parameters:
    # Reference: hover (at [0, 0, height]), circle (radius 1 m, period 10 s, at height),
    # six_dof (figure-eight with roll/pitch/yaw sinusoids of 5/5/10 deg, at height), or external
    # (subscribe /reference, trajectory_msgs/MultiDOFJointTrajectory). Read-only.
    trajectory: hover
    height: 1.0                 # m, world z of the built-in trajectories
    # Gains as closed-loop frequencies, scaled by the structure's mass M and inertia J_S so any
    # structure gets the same poles (dynamic: ros2 param set works in flight).
    position_frequency: 2.0     # rad/s
    position_damping: 1.0       # damping ratio
    integral_ratio: 0.0         # Ki = M wp^3 * ratio; 0 = PD (< 2 position_damping)
    integral_limit: 0.02        # m s, anti wind-up bound of the position-error integral
    attitude_frequency: 6.0     # rad/s (below the 10 rad/s module angle loop)
    attitude_damping: 1.0       # damping ratio
    world_frame: world
    structure_frame: structure
