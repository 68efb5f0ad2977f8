# Parameters of modquad_sim's simulator_node (declared with descriptors and ranges in
# simulator_node.py). The control rate comes from control.yaml, shared with the controller:
#   ros2 run modquad_sim simulator_node --ros-args \
#     --params-file share/modquad_bringup/config/control.yaml \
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
    # Module faults for scripted runs: "id:time:kind[:factor]", time = s of sim time after the
    # flight start (load or reset), kind dead | weak (factor = remaining fraction of max
    # thrust, in [0, 1)) | stuck (actuator frozen, still pushing); e.g.
    #   faults: ["m03:5.0:dead", "m07:2.5:weak:0.4"]
    # [""] = none (a ROS string array cannot be empty). At run time: the ~/inject_fault service.
    faults: [""]
    # Disturbances (deterministic for gust_seed; zero = none)
    wind_force: [0.0, 0.0, 0.0]        # N, world [x, y, z]: constant force on the structure
    wind_torque: [0.0, 0.0, 0.0]       # N m, structure axes: constant torque about the mass centre
    gust_force_std: [0.0, 0.0, 0.0]    # N, world, >= 0: std of the first-order Gauss-Markov gust
    gust_torque_std: [0.0, 0.0, 0.0]   # N m, structure axes, >= 0: std of the gust torque
    gust_time_constant: 1.0            # s, correlation time tau_g: autocorrelation exp(-dt/tau_g)
    gust_sample_period: 0.01           # s, sample-and-hold period; a multiple of the physics step
    gust_seed: 0                       # seed of the gust generator (independent of `seed`)
    payload_mass: 0.0                  # kg, fixed at the mass centre at payload_time; 0 = none
    payload_inertia: [0.0, 0.0, 0.0]   # kg m^2 >= 0, payload principal moments about its centre
    payload_time: 0.0                  # s of sim time after the flight start
    # Initial pose (also the pose the reset service returns to), at rest, level
    initial_position: [0.0, 0.0, 0.0]   # m, world; z >= 0 (0 = on the ground)
    initial_yaw: 0.0              # rad
    # Outputs
    marker_rate: 10.0             # Hz of sim time for /structure_markers, 0 = off
    marker_scale: 0.01            # m of arrow per N of module force
    lockstep_resend_period: 0.5   # s (wall): re-publish /odom t_k while no command answers it
    world_frame: world
    structure_frame: structure
