"""modquad_bringup: the one package that knows planner, simulator and controller together.

Pure (numpy, no rclpy): :mod:`.runner` (the ROS-free closed loop: the simulator core and the
controller at the control rate), :mod:`.runner_cli` (``modquad-fly``), :mod:`.evaluation` (the
paper's evaluation, ``ros2_ws/reproduce.sh``). Data: ``launch/flight.launch.py`` (planner,
simulator, controller, optional recorder) and ``config/control.yaml`` (the control rate and time
mode shared by simulator and controller). modquad_opt, modquad_sim and modquad_ctrl never import
each other; what wires them together lives here.
"""
