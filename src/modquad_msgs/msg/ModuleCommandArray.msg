# Actuator commands (or, on /module_states, the actuator state actually applied) for all
# modules of one structure. One entry per module in every array, in structure order
# (the order of FlightStructure.modules). The simulator rejects a message whose
# structure_id or array lengths do not match its current structure.
# Module i's force in the structure frame:
#   F_i = [sin(twist), -sin(tilt) cos(twist), cos(tilt) cos(twist)] * thrust.

# stamp = stamp of the state (odometry) this command answers; frame_id = "structure".
std_msgs/Header header

# structure_id of the FlightStructure these commands are for.
string structure_id

# Tilt angle alpha of each module's thrust axis (rotation about the module x axis), rad.
float64[] tilt

# Twist angle beta of each module's thrust axis (rotation about the tilted y axis), rad.
float64[] twist

# Thrust of each module along its thrust axis, N (>= 0).
float64[] thrust
