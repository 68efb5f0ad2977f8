# One point of a re-plan's Pareto front (planner_node, srv/action PlanStructure): the best
# layout found that moves at most `max_moves` modules of the flying structure.

# The move budget of this point.
int32 max_moves

# Modules it really moves (<= max_moves): modules of both inventories whose cell differs from
# their current one under the best grid translation. New modules are docked, not moves.
int32 moves

# Fitness of the layout (see FlightStructure.fitness).
float64 fitness

# Hover thrust margin of the layout, N (min over actuated modules of max_thrust - hover thrust).
float64 hover_margin

# Grid cells of the layout in the current structure's frame (units of module_size), n x 2
# row-major, rows in the order of the request's modules.
int32[] cells
