# One step of a docking sequence (planner_node re-plan): exactly one module changes.

# "drop" (a removed module undocks and leaves), "move" (a module undocks and docks into an
# empty cell next to another module), "dock" (a new module docks).
string kind

# The module of the step.
string module_id

# Cell (x, y) it leaves, grid cells in the current structure's frame; empty for "dock".
int32[] from_cell

# Cell (x, y) it docks into; empty for "drop".
int32[] to_cell

# Fitness and hover thrust margin (N; -inf when under-actuated) of the structure after the step.
float64 fitness
float64 hover_margin

# False when the structure after the step is under-actuated (its actuated modules collinear).
bool over_actuated

# True for an extra move to a temporary cell (the sequence is then longer than one step per
# module that differs).
bool parking
