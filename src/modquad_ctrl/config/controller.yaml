# Parameters of modquad_ctrl's controller_node (declared with descriptors and ranges in
# controller_node.py). The control rate comes from control.yaml, shared with the simulator:
#   ros2 run modquad_ctrl controller_node --ros-args \
#     --params-file share/modquad_bringup/config/control.yaml \
#     --params-file share/modquad_ctrl/config/controller.yaml
controller_node:
  ros__parameters:
    # Reference: hover (at [0, 0, height]), circle (radius 1 m, period 10 s, at height),
    # six_dof (figure-eight with roll/pitch/yaw sinusoids of 5/5/10 deg, at height), or external
    # (subscribe /reference, trajectory_msgs/MultiDOFJointTrajectory). Read-only.
    trajectory: hover
    height: 1.0                 # m, world z of the built-in trajectories
    # six_dof's attitude sinusoids (read-only): roll, pitch, yaw amplitudes (deg) and periods (s)
    # (the study's aggressive reference: [20.0, 20.0, 40.0] and [2.0, 2.5, 3.0])
    attitude_amplitude: [5.0, 5.0, 10.0]
    attitude_period: [4.0, 5.0, 6.0]
    # Flight phases (read-only; README "Flight phases"): on_ground -> takeoff -> flight ->
    # landing -> landed. auto_takeoff: take off at the first /odom (external trajectory: at the
    # first /reference); false: wait for the takeoff service. Landing (the land service)
    # descends at descent_speed (<= 0.5 m/s) and reaches the ground at touchdown_speed (<= 0.3).
    auto_takeoff: true
    ground_height: 0.0          # m, world z of the mass centre resting on the ground
    descent_speed: 0.4          # m/s
    touchdown_speed: 0.2        # m/s
    # Reference governor (read-only, thrust_limited only): the acceleration feed-forward scaled
    # so the demanded wrench stays reachable, the attitude shrunk while even the feedback is not.
    reference_governor: true
    diagnostics_period: 1.0     # s of the node clock between /diagnostics heartbeats (0 = off)
    # Gains as closed-loop frequencies times the gain model's mass M_g and inertia J_g (below):
    # the structure's M and J_S with gain_mode scaled (every structure gets the same poles),
    # nominal_mass / nominal_inertia with fixed. Dynamic but flight-locked: ros2 param set is
    # refused while airborne, and on the ground unless each loop, as realised on the flown
    # structure, stays below module_angle_bandwidth / 1.5 (README "Security model").
    position_frequency: 2.0     # rad/s
    position_damping: 1.0       # damping ratio
    integral_ratio: 0.14814814814814814  # Ki = M_g wp^3 * ratio = 4/27: all poles real; 0 = PD
    integral_limit: 1.25        # m s, anti wind-up bound: carries 1.5 x a payload of 10 % of M
    attitude_frequency: 6.0     # rad/s (below the 10 rad/s module angle loop)
    attitude_damping: 1.0       # damping ratio
    # Allocation (read-only): thrust_limited = min sum |F_i|^2 with W F = u and
    # |F_i| <= available max thrust (the lexicographic reachable wrench when out of reach, in
    # allocation_priority's order); min_norm = pinv(W) u, the simulator clips.
    allocation: thrust_limited
    # Priority of a demand out of reach (read-only; thrust_limited): weight_first = weight
    # support along world z, then the torque, then the horizontal force (torque_first swaps the
    # first two); each cut level gives allocation_priority_margin of its largest reachable
    # fraction to the levels below (benchmarks/bench_priority_order.py).
    allocation_priority: weight_first
    allocation_priority_margin: 0.05
    # Gain model (dynamic): scaled = gains from the structure's M and J_S (same poles for every
    # structure); fixed = the same Kp, Kd, K_R, K_w for every structure, from nominal_mass and
    # nominal_inertia. feedforward_model: M and J_S of the feed-forward and gyroscopic terms
    # (true = the structure's, nominal = the nominal ones, none = no a_ref / gyroscopic /
    # angular feed-forward; the weight is still compensated, with the structure's true mass).
    # Used (fixed / nominal), the nominal model must be within a factor 2 of the flown
    # structure's mass and moments, the mass within 10 % with feedforward_model nominal.
    gain_mode: scaled
    nominal_mass: 1.0           # kg (0.01 .. 10000)
    nominal_inertia: [0.05, 0.05, 0.1]  # kg m^2, principal moments x, y, z (1e-6 .. 1e5)
    feedforward_model: "true"   # true | nominal | none (quoted: YAML would read a boolean)
    module_angle_bandwidth: 10.0  # rad/s, the modules' own attitude loop (read-only)
    odom_timeout: 0.2           # s of the node clock without /odom -> open-loop descent (0 = off)
    future_stamp_tolerance: 0.05  # s (0 .. 10); an /odom stamped later than clock + this: rejected
    world_frame: world
    structure_frame: structure
