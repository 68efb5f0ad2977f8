"""modquad_opt: the structure model, the fitness, the optimizers and the planner node.

Core (numpy/scipy, no rclpy): :mod:`.structure` (AIM <-> cells <-> positions, J_S),
:mod:`.inventory` and :mod:`.module_model` (modules), :mod:`.fitness` (vectorised closed form and
the per-structure reference), :mod:`.ga` + :mod:`.tree_ops` (the paper's GA), :mod:`.exhaustive`
+ :mod:`.polyomino` (exact baseline), :mod:`.iterated_local_search` (the default optimizer, with
:mod:`.compact_layouts`, :mod:`.moment_sums`, :mod:`.layout_neighbourhoods`, :mod:`.removability`),
:mod:`.optimizer` (the contract of every optimizer), :mod:`.planner` (the front door),
:mod:`.structure_file` (structure files), :mod:`.cli` (``modquad-plan``). ROS boundary:
:mod:`.conversions`, :mod:`.planner_node`, :mod:`.plan_client` (shared node glue:
:mod:`modquad_common.ros`).
"""
