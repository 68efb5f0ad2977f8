# One flying module (a quadrotor in its square frame) of a modular structure.
# Units are SI (REP-103).

# Unique name of the module within one inventory, e.g. "m07".
string id

# Mass of the module, kg (> 0).
float64 mass

# Principal moments of inertia (Ixx, Iyy, Izz) about the module centre, in the module
# frame (axes parallel to the structure frame), kg m^2.
geometry_msgs/Vector3 inertia

# Largest total thrust the module's rotors can produce along its thrust axis, N (> 0).
float64 max_thrust
