# Applied actuator state and health of every module of the flying structure (published by
# simulator_node on /module_states at every control period). One entry per module in every
# array, in structure order (the order of FlightStructure.modules).
# Module i's force in the structure frame (as for ModuleCommandArray):
#   F_i = [sin(twist), -sin(tilt) cos(twist), cos(tilt) cos(twist)] * thrust.

# Health codes (values of `health`).
uint8 HEALTHY=0
# max thrust scaled by a factor in [0, 1); the module still follows its commands below the cap.
uint8 WEAK=1
# actuator frozen at its state when the fault struck; it keeps pushing with that force and
# ignores commands (its frozen force is tilt/twist/thrust below).
uint8 STUCK=2
# no thrust at all; the module keeps its mass (dead weight).
uint8 DEAD=3

# stamp = sim time of this state (the stamp of the /odom published with it);
# frame_id = "structure".
std_msgs/Header header

# structure_id of the FlightStructure the simulator is flying.
string structure_id

# Applied tilt angle alpha of each module's thrust axis (rotation about the module x axis),
# rad, wrapped to [-pi, pi).
float64[] tilt

# Applied twist angle beta of each module's thrust axis (rotation about the tilted y axis),
# rad, wrapped to [-pi, pi).
float64[] twist

# Applied thrust of each module along its thrust axis, N (>= 0).
float64[] thrust

# Largest thrust each module can give now, N (>= 0): max_thrust when HEALTHY,
# factor * max_thrust when WEAK, 0 when DEAD, the frozen thrust when STUCK.
float64[] available_max_thrust

# Health code of each module: HEALTHY, WEAK, STUCK or DEAD (constants above).
uint8[] health
