# A planned flight structure: which modules dock to which faces, where each module sits,
# and the quality measures of the layout. Published latched (reliable + transient local)
# on /flight_structure.
# Frames: "structure" has its origin at the mass centre, x/y in the docking plane, z up.

# stamp = time the structure was planned; frame_id = "structure".
std_msgs/Header header

# Identifier of this layout; a new value for every new layout (consumers compare it with
# the structure_id of ModuleCommandArray).
string structure_id

# The n modules, in structure order (index i here = module i + 1 in aim).
Module[] modules

# Assembly incidence matrix, n x 4, row-major (length 4 n).
# aim[4 i + p] = j means face p+1 of module i+1 docks to module j (1-based); 0 = free face.
# Faces f1..f4 step +x, +y, -x, -y by module_size.
int32[] aim

# d_i: position of module i's centre relative to the mass centre, structure frame, m
# (z = 0). One entry per module, in structure order.
geometry_msgs/Point[] positions

# Edge length of one square module (distance between docked module centres), m.
float64 module_size

# Fitness of the layout (paper eq. fitness, higher is better, <= 0):
#   -lambda1 cond(D-bar) - lambda2 / sigma_min(D-bar)^2,  D-bar = J_S^-1 [d_1]x .. [d_n]x
# -inf when under-actuated (all modules collinear).
float64 fitness

# Condition number sigma_max / sigma_min of D-bar = J_S^-1 [d_1]x .. [d_n]x (the map from
# module forces to angular acceleration; dimensionless); inf when under-actuated.
float64 condition_number

# Smallest singular value sigma_min of D-bar, 1/(kg m) (rad/s^2 of angular acceleration per N
# of module force); 0 when under-actuated.
float64 smallest_singular_value

# True when the structure can produce any 6-D wrench (modules not all collinear).
bool over_actuated

# min over modules of (max_thrust - minimum-norm hover thrust of that module), N.
# Negative = the structure cannot hover within the thrust limits.
float64 hover_thrust_margin

# J_S: total inertia of the structure about its mass centre, structure frame, row-major
# 3 x 3, kg m^2.
float64[9] total_inertia

# Method that produced the layout: one of "ga1", "ga2", "exhaustive" (or another name the
# planner documents).
string method

# Seed of the random process that produced the layout; -1 = unseeded / not applicable.
int64 seed
