"""Helpers for the node tests: start an installed executable, build messages, spin with deadlines.

Import only after ``pytest.importorskip("rclpy")``.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import time

from geometry_msgs.msg import Point
import rclpy
import yaml

from modquad_common.ros.messages import module_command_array
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import Module as ModuleMsg
from modquad_msgs.msg import ModuleCommandArray

REPO = Path(__file__).resolve().parent.parent
INSTALL = REPO / "ros2_ws" / "install"


def find_installed(package: str, executable: str) -> Path:
    """Path of an installed executable.

    ros2_ws/install first, then the AMENT_PREFIX_PATH prefixes.
    """
    prefixes = [INSTALL / package] + [
        Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p
    ]
    for prefix in prefixes:
        candidate = prefix / "lib" / package / executable
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(
        f"{package}/{executable} is not installed (run bash ros2_ws/bootstrap.sh)"
    )


def share_file(package: str, relative: str) -> Path:
    """A file installed under share/<package>/ (ros2_ws/install first, else the source tree)."""
    installed = INSTALL / package / "share" / package / relative
    return installed if installed.is_file() else REPO / "src" / package / relative


def ros_env() -> dict[str, str]:
    """Environment for a node subprocess: localhost-only discovery, the test run's domain, and
    unbuffered output so the log can be read while it runs.
    """
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


class NodeProcess:
    """An installed node run as a subprocess.

    Output in ``log_path``; always stopped by ``stop``.
    """

    def __init__(self, package: str, executable: str, ros_args: list[str], log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "w")
        command = [str(find_installed(package, executable)), "--ros-args", *ros_args]
        self.process = subprocess.Popen(
            command,
            env=ros_env(),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def log(self) -> str:
        return self.log_path.read_text()

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT (a clean Ctrl-C), then SIGKILL after ``timeout`` s; returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout)
        self._log.close()
        return self.process.returncode


def spin_until(executor, predicate, timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` s (wall) have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


def structure_msg(structure, structure_id: str) -> FlightStructureMsg:
    """A FlightStructure message of a modquad_opt FlightStructure (the fields the simulator reads
    plus J_S).
    """
    msg = FlightStructureMsg(structure_id=structure_id, module_size=float(structure.module_size))
    msg.header.frame_id = "structure"
    for module in structure.modules:
        entry = ModuleMsg(
            id=module.id, mass=float(module.mass), max_thrust=float(module.max_thrust)
        )
        entry.inertia.x, entry.inertia.y, entry.inertia.z = (float(j) for j in module.inertia)
        msg.modules.append(entry)
    msg.aim = [int(a) for a in structure.aim.ravel()]
    msg.positions = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in structure.positions]
    msg.total_inertia = [float(j) for j in structure.inertia.ravel()]
    msg.over_actuated = bool(structure.over_actuated)
    return msg


def command_msg(command, structure_id: str, stamp) -> ModuleCommandArray:
    """A ModuleCommandArray of an (n, 3) command (tilt, twist, thrust) answering ``stamp``, in
    the structure frame.
    """
    return module_command_array(command, structure_id, stamp, "structure")


__all__ = [
    "NodeProcess",
    "command_msg",
    "find_installed",
    "rclpy",
    "share_file",
    "start_simulator",
    "spin_until",
    "structure_msg",
]


def start_simulator(tmp_path, name: str, **overrides) -> NodeProcess:
    """The installed simulator_node with the shipped YAMLs plus ``overrides`` in a third params
    file (``-p`` overrides are dropped by rcl when a ``/**`` params file such as control.yaml is
    loaded, so they go in a node-named file, loaded last).
    """
    override_file = tmp_path / f"{name}_overrides.yaml"
    override_file.write_text(yaml.safe_dump({"simulator_node": {"ros__parameters": overrides}}))
    ros_args = [
        "--params-file",
        str(share_file("modquad_bringup", "config/control.yaml")),
        "--params-file",
        str(share_file("modquad_sim", "config/simulator.yaml")),
        "--params-file",
        str(override_file),
    ]
    return NodeProcess("modquad_sim", "simulator_node", ros_args, tmp_path / f"{name}.log")
