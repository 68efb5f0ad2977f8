"""Helpers of the flight tests over DDS: the installed simulator and controller with params
files, and a recorder of what they publish (on the shared test node).

Import only after ``pytest.importorskip("rclpy")``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sim_helpers import share_file, structure_msg
from std_msgs.msg import String
import yaml

from modquad_ctrl.conversions import state_from_odometry
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
NS = 1_000_000_000
#: s wall for a node to start.
START_TIMEOUT = 20.0
#: Controller parameters of the study's aggressive 6-DoF reference (regimes b-d).
AGGRESSIVE = {
    "trajectory": "six_dof",
    "attitude_amplitude": [20.0, 20.0, 40.0],
    "attitude_period": [2.0, 2.5, 3.0],
}


def stamp_of(msg) -> int:
    """Header stamp of ``msg`` in ns."""
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def params_file(tmp_path: Path, name: str, node: str, values: dict) -> str:
    """A params file for ``node`` with ``values`` (loaded last: a ``/**`` file drops ``-p``)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return str(path)


def start_graph(
    start_executable: Callable,
    tmp_path: Path,
    controller: dict | None,
    simulator: dict | None,
    controller_remaps: Sequence[str] = (),
    name: str = "graph",
) -> list:
    """simulator_node and/or controller_node (None: not started) with the shipped YAMLs plus
    ``simulator`` / ``controller`` values; returns the processes once each says it is ready.
    """
    control = str(share_file("modquad_bringup", "config/control.yaml"))
    started = []
    if simulator is not None:
        sim = start_executable(
            "modquad_sim",
            "simulator_node",
            "--ros-args",
            "--params-file",
            control,
            "--params-file",
            str(share_file("modquad_sim", "config/simulator.yaml")),
            "--params-file",
            params_file(tmp_path, f"{name}_sim", "simulator_node", simulator),
        )
        started.append((sim, "simulator ready"))
    if controller is not None:
        remaps = [arg for remap in controller_remaps for arg in ("-r", remap)]
        ctrl = start_executable(
            "modquad_ctrl",
            "controller_node",
            "--ros-args",
            *remaps,
            "--params-file",
            control,
            "--params-file",
            str(share_file("modquad_ctrl", "config/controller.yaml")),
            "--params-file",
            params_file(tmp_path, f"{name}_ctrl", "controller_node", controller),
        )
        started.append((ctrl, "controller ready"))
    for process, text in started:
        assert process.wait_for_output(text, START_TIMEOUT), process.output()[-3000:]
    return [process for process, _ in started]


class Recorder:
    """What the graph publishes, on the shared test node: ground truth, commands, module states,
    the controller's status and /diagnostics; publishers of /flight_structure and /odom.
    """

    def __init__(self, ros) -> None:
        node = self.node = ros.node
        self.truth: list[Odometry] = []
        self.commands: list[ModuleCommandArray] = []
        self.states: list[ModuleStateArray] = []
        self.statuses: list[str] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.subscriptions = [
            node.create_subscription(Odometry, "ground_truth/odom", self.truth.append, 1000),
            node.create_subscription(
                ModuleCommandArray, "module_commands", self.commands.append, 1000
            ),
            node.create_subscription(ModuleStateArray, "module_states", self.states.append, 1000),
            node.create_subscription(
                String, "controller_node/status", lambda m: self.statuses.append(m.data), LATCHED
            ),
            node.create_subscription(
                DiagnosticArray, "/diagnostics", self.diagnostics.append, 100
            ),
        ]
        self.structure_pub = node.create_publisher(FlightStructureMsg, "flight_structure", LATCHED)
        self.odom_pub = node.create_publisher(Odometry, "odom", 10)
        self.states_pub = node.create_publisher(ModuleStateArray, "module_states", 10)

    def publish_structure(self, structure, structure_id: str) -> None:
        self.structure_pub.publish(structure_msg(structure, structure_id))

    def sim_time(self) -> float:
        """s: the stamp of the newest ground truth."""
        return max((stamp_of(m) for m in self.truth), default=0) / NS

    def truth_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(t (N,) s, state rows (N, 6): position m and velocity m/s, world) by stamp (the
        twist of /ground_truth/odom is in the structure frame: rotated to the world here, so
        that a tilted structure's lateral speed does not read as a vertical one).
        """
        rows = sorted(self.truth, key=stamp_of)
        t = np.array([stamp_of(m) / NS for m in rows])
        data = np.array([state_from_odometry(m)[0:6] for m in rows]).reshape(-1, 6)
        return t, data

    def phases(self) -> list[str]:
        """The phase key-value of every /diagnostics received, in order."""
        return [
            next(kv.value for kv in d.status[0].values if kv.key == "phase")
            for d in self.diagnostics
        ]

    def over_limit(self, tolerance: float = 1e-6) -> tuple[int, int]:
        """(commands above the available max thrust of the /module_states with their stamp, by
        a driven module (not STUCK), + ``tolerance`` N; commands that had such a /module_states).
        """
        states = {(stamp_of(s), s.structure_id): s for s in self.states}
        over = paired = 0
        for command in self.commands:
            state = states.get((stamp_of(command), command.structure_id))
            if state is None:
                continue
            paired += 1
            driven = np.array(state.health) != ModuleStateArray.STUCK
            thrust = np.array(command.thrust)[driven]
            available = np.array(state.available_max_thrust)[driven]
            over += int(np.any(thrust > available + tolerance))
        return over, paired

    def close(self) -> None:
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        for pub in (self.structure_pub, self.odom_pub, self.states_pub):
            self.node.destroy_publisher(pub)


__all__ = [
    "AGGRESSIVE",
    "LATCHED",
    "NS",
    "Recorder",
    "START_TIMEOUT",
    "params_file",
    "stamp_of",
    "start_graph",
]
