# Parameters of modquad_opt planner_node (the node's built-in defaults are the same values).
#   ros2 run modquad_opt planner_node --ros-args --params-file $(ros2 pkg prefix modquad_opt)/share/modquad_opt/config/planner.yaml
# A request's method / seed / time_limit override method / seed / time_limit below
# (sentinels in modquad_msgs/srv/PlanStructure.srv: "" , negative, negative).
planner_node:
  ros__parameters:
    # Optimizer when a request's method is "": default (iterated local search), ga1, ga2
    # (the paper's GA presets, Table II) or exhaustive (exact enumeration, small n only).
    method: default
    # RNG seed when a request's seed is negative; -1 = a fresh seed per plan (reported in the
    # answer's structure.seed, so the plan can be repeated). Range -1 .. 2^62.
    seed: -1
    # Side l of one square module frame = distance between docked module centres, m (0.01 .. 10).
    module_size: 0.4
    # Fitness weights (0 .. 1e6, not both 0), eq. (fitness) of the paper:
    #   fitness = -lambda1 cond(D_bar) - lambda2 / sigma_min(D_bar)^2
    # lambda1 weighs the dimensionless condition number, lambda2 (kg^-2 m^-2) the squared
    # inverse smallest singular value (kg^2 m^2).
    lambda1: 1.0
    lambda2: 1.0
    # Beyond the paper: weight of the minimum-norm level-hover thrust energy sum_i T_i^2 (N^2),
    # 1/N^2 (0 .. 1e6): fitness -= lambda3 E_hover. 0 = the paper's fitness exactly. A request's
    # lambda3 overrides it unless negative.
    lambda3: 0.0
    # Wall-time budget of a plan when a request's time_limit is negative, s; 0 = no limit
    # (0 .. 86400). On expiry the best layout so far is returned.
    time_limit: 0.0
    # Wall-time limit of an exhaustive plan whose time limit (request, or time_limit above) is
    # 0 = none, s (0 .. 86400); 0 = exhaustive plans may run unbounded (n = 10: about an hour).
    exhaustive_time_limit: 60.0
    # default / exhaustive methods: accept only layouts whose minimum-norm hover thrusts stay
    # within every module's max_thrust (the GA presets never apply it, as published).
    hover_constraint: true
    # Saved structure file (.json / .yaml written by modquad-plan --output) to publish on
    # /flight_structure at start and whenever this is set; "" = none. A file that cannot be
    # loaded is rejected with the reason (at start: the node exits with the reason). It must lie
    # inside one of structure_dirs, else it is refused without being opened.
    structure_file: ""
    # Directories structure_file may point into (read-only: only at start, e.g. from this file).
    # "package://modquad_opt" = the package's share directory; other entries are paths, relative
    # ones from the node's working directory ("." = the directory it was started in).
    structure_dirs: ["package://modquad_opt", "."]
    # Frame of the /structure_markers markers (read-only).
    marker_frame: world
