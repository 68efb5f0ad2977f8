# Parameters of modquad_sim's simulator_node (declared with descriptors and ranges in
# simulator_node.py). The control rate comes from control.yaml, shared with the controller:
#   ros2 run modquad_sim simulator_node --ros-args \
#     --params-file share/modquad_sim/config/control.yaml \
#     --params-file share/modquad_sim/config/simulator.yaml
simulator_node:
  ros__parameters:
    # "realtime": physics paced by the wall clock, publishing at control_rate;
    # "lockstep": publish /odom stamped t_k, wait for /module_commands stamped t_k, integrate
    # one control period, publish t_k+1 (deterministic, as fast as the controller answers).
    time_mode: realtime
    physics_rate: 1000.0          # Hz, RK4 steps; an integer multiple of control_rate
    seed: 0                       # seed of the measurement noise (same seed -> same run)
    # Module actuators (first-order lags, integrated in closed form)
    thrust_time_constant: 0.04    # s, rotor speed time constant
    angle_time_constant: 0.1      # s, module attitude loop that sets tilt / twist
    thrust_rate_limit: 0.0        # N/s, 0 = no limit
    angle_rate_limit: 0.0         # rad/s, 0 = no limit
    # Measurement noise on /odom (std per axis)
    position_noise_std: 0.005     # m
    velocity_noise_std: 0.02      # m/s
    attitude_noise_std: 0.005     # rad
    rate_noise_std: 0.01          # rad/s
    # Faults
    command_timeout: 0.5          # s of sim time; older commands -> thrust decays to zero
    max_speed: 200.0              # m/s, beyond it the run is declared diverged
    max_rate: 200.0               # rad/s, likewise for the body rates
    # Initial pose (also the pose the reset service returns to), at rest, level
    initial_position: [0.0, 0.0, 0.0]   # m, world; z >= 0 (0 = on the ground)
    initial_yaw: 0.0              # rad
    # Outputs
    marker_rate: 10.0             # Hz of sim time for /structure_markers, 0 = off
    marker_scale: 0.01            # m of arrow per N of module force
    lockstep_resend_period: 0.5   # s (wall): re-publish /odom t_k while no command answers it
    world_frame: world
    structure_frame: structure
