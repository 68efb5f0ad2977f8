"""modquad_opt: the fitness, the optimizers, re-planning and the planner node (depends on
modquad_common and modquad_msgs only).

The structure model itself (modules, inventories, AIM <-> cells <-> positions, J_S, W) is the
shared one of :mod:`modquad_common`. Core (numpy, no rclpy):

* :mod:`.model`: the planner's model of a layout -- :mod:`.model.fitness` (vectorised closed
  form and the per-structure reference), :mod:`.model.moment_sums`, :mod:`.model.polyomino`,
  :mod:`.model.compact_layouts`, :mod:`.model.layout_graph` (connectivity, which modules may
  move);
* :mod:`.search`: the optimizers -- :mod:`.search.optimizer` (the contract every optimizer
  follows), :mod:`.search.registry` (the one table of methods), :mod:`.search.ga` +
  :mod:`.search.tree_ops` (the paper's GA), :mod:`.search.exhaustive` (exact baseline),
  :mod:`.search.iterated_local_search` (the default, with
  :mod:`.search.layout_neighbourhoods`);
* :mod:`.reconfigure`: re-planning from a flying layout -- :mod:`.reconfigure.replan`,
  :mod:`.reconfigure.docking`, :mod:`.reconfigure.replan_exact`,
  :mod:`.reconfigure.fault_replan`, :mod:`.reconfigure.report`;
* :mod:`.planner` (the front door), :mod:`.structure_file` (structure files), :mod:`.plot`,
  :mod:`.errors`, :mod:`.cli` (``modquad-plan``), :mod:`.fault_replan_cli`
  (``modquad-replan-fault``).

ROS boundary: :mod:`.ros` -- :mod:`.ros.conversions`, :mod:`.ros.planner_node`,
:mod:`.ros.plan_client` (shared node glue: :mod:`modquad_common.ros`).
"""
