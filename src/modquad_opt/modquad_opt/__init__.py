"""modquad_opt: the structure model, the fitness, the optimizers and the planner node.

Core (numpy/scipy, no rclpy): :mod:`.structure` (AIM <-> cells <-> positions, J_S),
:mod:`.inventory` and :mod:`.module_model` (modules), :mod:`.fitness` (vectorised closed form and
the per-structure reference), :mod:`.ga` + :mod:`.tree_ops` (the paper's GA), :mod:`.exhaustive`
+ :mod:`.polyomino` (exact baseline), :mod:`.local_search` (the default optimizer),
:mod:`.planner` (the front door), :mod:`.results` (structure files), :mod:`.cli`
(``modquad-plan``). ROS boundary: :mod:`.conversions`, :mod:`.planner_node`, :mod:`.plan_client`,
:mod:`.node_main`.
"""
