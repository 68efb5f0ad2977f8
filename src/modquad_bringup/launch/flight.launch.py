"""Plan, fly and (optionally) record a structure: the nodes and params files of run_flight.sh.

    ros2 launch modquad_bringup flight.launch.py [trajectory:=six_dof] [time_mode:=lockstep]
        [record:=false] [bag:=modquad_flight]

Starts planner_node (planner.yaml), simulator_node (control.yaml + simulator.yaml) and
controller_node (control.yaml + controller.yaml, ``use_sim_time``: it runs on the simulator's
/clock in both time modes), and the recorder when ``record:=true``. Then
plan a structure, e.g. ``modquad-plan --service five_equal``: the planner latches it on
/flight_structure, the simulator and the controller take it and fly it. ``time_mode`` and
``trajectory`` are given to the nodes as a params file loaded last (launch_ros writes the dicts
below to one), as run_flight.sh does: a ``/**`` params file such as control.yaml makes rcl drop
``-p`` overrides.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def config(package: str, name: str) -> str:
    """Path of ``share/<package>/config/<name>`` in the install."""
    return os.path.join(get_package_share_directory(package), "config", name)


def generate_launch_description() -> LaunchDescription:
    """Planner, simulator, controller and the optional recorder."""
    trajectory = LaunchConfiguration("trajectory")
    time_mode = LaunchConfiguration("time_mode")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "trajectory",
                default_value="six_dof",
                description="controller reference: hover | circle | six_dof | external",
            ),
            DeclareLaunchArgument(
                "time_mode",
                default_value="lockstep",
                description="simulator time: lockstep (deterministic, sim time) | realtime",
            ),
            DeclareLaunchArgument(
                "record", default_value="false", description="also start the bag recorder"
            ),
            DeclareLaunchArgument(
                "bag",
                default_value="modquad_flight",
                description="bag directory of the recorder (must not exist)",
            ),
            Node(
                package="modquad_opt",
                executable="planner_node",
                name="planner_node",
                parameters=[config("modquad_opt", "planner.yaml")],
                output="screen",
            ),
            Node(
                package="modquad_sim",
                executable="simulator_node",
                name="simulator_node",
                parameters=[
                    config("modquad_bringup", "control.yaml"),
                    config("modquad_sim", "simulator.yaml"),
                    {"time_mode": time_mode},
                ],
                output="screen",
            ),
            Node(
                package="modquad_ctrl",
                executable="controller_node",
                name="controller_node",
                parameters=[
                    config("modquad_bringup", "control.yaml"),
                    config("modquad_ctrl", "controller.yaml"),
                    # on the simulator's /clock in both time modes: every stamp it writes (the
                    # /odom-loss failsafe's too) is in the simulator's time
                    {"trajectory": trajectory, "use_sim_time": True},
                ],
                output="screen",
            ),
            Node(
                package="modquad_sim",
                executable="recorder",
                name="recorder",
                parameters=[{"output": LaunchConfiguration("bag")}],
                condition=IfCondition(LaunchConfiguration("record")),
                output="screen",
            ),
        ]
    )
