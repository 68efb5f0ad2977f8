"""The pure cores never import rclpy or a message package (DESIGN.md: pure cores, thin nodes).

Every module of the modquad Python packages is imported in a fresh interpreter in which a
meta-path finder refuses rclpy, rosidl/rmw and every ROS interface package (modquad_msgs and
any ``*_msgs`` / ``*_srvs`` / ``*_interfaces``): importing them raises ImportError. The modules
of the ROS boundary (:data:`BOUNDARY`) are exempt; every other module, including any added
later, is a core by this rule and must import.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("modquad_common", "modquad_opt", "modquad_sim", "modquad_ctrl")

#: The ROS boundary: nodes (``*_node``), the spin/main helper, message conversions, the
#: recorder node, and the ROS part of modquad_common. Matched against the dotted module name.
BOUNDARY = re.compile(
    r"(_node$|\.node_main$|\.conversions$|\.recorder$|^modquad_common\.ros(\.|$))"
)

#: Top-level names a core must not import (the check runs in the child interpreter).
BLOCKER = r"""
import importlib.abc, json, re, sys, traceback

BLOCKED = re.compile(
    r"^(rclpy|rpyutils|rosidl\w*|rmw\w*|modquad_msgs|\w+_msgs|\w+_srvs|\w+_interfaces)$"
)


class RefuseRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if BLOCKED.match(name.partition(".")[0]):
            raise ImportError(f"{name} is blocked: a core module must not import ROS")
        return None


sys.meta_path.insert(0, RefuseRos())
failures = {}
for module in sys.argv[1:]:
    try:
        __import__(module)
    except Exception:
        failures[module] = traceback.format_exc(limit=-3)
print(json.dumps(failures))
"""


def package_sources() -> dict[str, Path]:
    """``{package: source dir of its Python package}`` of the packages in this tree."""
    found = {}
    for package in PACKAGES:
        source = REPO / "src" / package / package
        if (source / "__init__.py").is_file():
            found[package] = source
    return found


def all_modules() -> list[str]:
    """Dotted names of every module of the packages (tests and setup.py are not modules)."""
    modules = []
    for source in package_sources().values():
        for path in sorted(source.rglob("*.py")):
            parts = path.relative_to(source.parent).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules.append(".".join(parts))
    return modules


def core_modules() -> list[str]:
    return [m for m in all_modules() if not BOUNDARY.search(m)]


def import_blocked(modules: list[str]) -> dict[str, str]:
    """Import ``modules`` in a child interpreter with ROS refused; ``{module: traceback}`` of the
    ones that failed.
    """
    python_path = [str(source.parent) for source in package_sources().values()]
    env_path = ":".join(python_path + sys.path)
    result = subprocess.run(
        [sys.executable, "-c", BLOCKER, *modules],
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"},
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_the_rule_sees_the_known_cores_and_boundary_modules():
    cores = core_modules()
    assert {"modquad_opt.fitness", "modquad_sim.dynamics", "modquad_ctrl.controller"} <= set(cores)
    boundary = set(all_modules()) - set(cores)
    assert {"modquad_opt.planner_node", "modquad_sim.simulator_node"} <= boundary
    assert not any(m.endswith("_node") for m in cores)


def test_every_core_module_imports_without_ros():
    failures = import_blocked(core_modules())
    assert not failures, "core modules that need ROS:\n" + "\n".join(
        f"{module}:\n{trace}" for module, trace in failures.items()
    )


def test_the_blocker_refuses_rclpy_and_message_packages():
    """The check can fail: a node module (which imports rclpy) is refused under the blocker."""
    pytest.importorskip("rclpy")
    failures = import_blocked(["modquad_opt.planner_node", "modquad_sim.conversions"])
    assert set(failures) == {"modquad_opt.planner_node", "modquad_sim.conversions"}
    assert all("blocked" in trace for trace in failures.values())
