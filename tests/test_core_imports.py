"""The pure cores never import rclpy or a message package (DESIGN.md: pure cores, thin nodes),
and the package graph is msgs <- common <- {opt, sim, ctrl} <- bringup (issue 14).

Every module of the modquad Python packages is imported in a fresh interpreter in which a
meta-path finder refuses rclpy, rosidl/rmw and every ROS interface package (modquad_msgs and
any ``*_msgs`` / ``*_srvs`` / ``*_interfaces``): importing them raises ImportError. The modules
of the ROS boundary (:data:`BOUNDARY`) are exempt; every other module, including any added
later, is a core by this rule and must import.

The graph: every import statement of every file of a package (its modules and its tests, at any
depth, lazy imports included) is read with ``ast``; opt, sim and ctrl never name each other or
bringup, common names none of them. And each core of opt, sim and ctrl imports in an interpreter
in which its sibling packages and modquad_bringup cannot be imported at all.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import subprocess
import sys

import pytest
from source_imports import imported_names

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("modquad_common", "modquad_opt", "modquad_sim", "modquad_ctrl", "modquad_bringup")
#: The middle layer of the graph: each may use modquad_common (and msgs), never one another.
SIBLINGS = ("modquad_opt", "modquad_sim", "modquad_ctrl")
#: What each package may import of the modquad Python packages (besides itself).
ALLOWED = {
    "modquad_common": set(),
    "modquad_opt": {"modquad_common"},
    "modquad_sim": {"modquad_common"},
    "modquad_ctrl": {"modquad_common"},
    "modquad_bringup": {"modquad_common", *SIBLINGS},
}

#: The ROS boundary: nodes (``*_node``), the spin/main helper, message conversions, the
#: recorder node, and the ROS part of modquad_common. Matched against the dotted module name.
BOUNDARY = re.compile(
    r"(_node$|\.node_main$|\.conversions$|\.recorder$|^modquad_common\.ros(\.|$))"
)

#: Top-level names a core must not import (the check runs in the child interpreter).
ROS_NAMES = r"rclpy|rpyutils|rosidl\w*|rmw\w*|modquad_msgs|\w+_msgs|\w+_srvs|\w+_interfaces"
BLOCKER = r"""
import importlib.abc, json, os, re, sys, traceback

BLOCKED = re.compile("^(" + os.environ["MODQUAD_BLOCKED"] + ")$")


class RefuseRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if BLOCKED.match(name.partition(".")[0]):
            raise ImportError(f"{name} is blocked: a core module must not import it")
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


def import_blocked(modules: list[str], blocked: str = ROS_NAMES) -> dict[str, str]:
    """Import ``modules`` in a child interpreter that refuses the top-level names matching the
    regex ``blocked`` (default: ROS); ``{module: traceback}`` of the ones that failed.
    """
    python_path = [str(source.parent) for source in package_sources().values()]
    env_path = ":".join(python_path + sys.path)
    result = subprocess.run(
        [sys.executable, "-c", BLOCKER, *modules],
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin", "MODQUAD_BLOCKED": blocked},
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_the_rule_sees_the_known_cores_and_boundary_modules():
    cores = core_modules()
    assert {"modquad_opt.model.fitness", "modquad_sim.dynamics", "modquad_ctrl.controller"} <= set(
        cores
    )
    boundary = set(all_modules()) - set(cores)
    assert {"modquad_opt.ros.planner_node", "modquad_sim.simulator_node"} <= boundary
    assert not any(m.endswith("_node") for m in cores)


def test_every_core_module_imports_without_ros():
    failures = import_blocked(core_modules())
    assert not failures, "core modules that need ROS:\n" + "\n".join(
        f"{module}:\n{trace}" for module, trace in failures.items()
    )


def test_the_blocker_refuses_rclpy_and_message_packages():
    """The check can fail: a node module (which imports rclpy) is refused under the blocker."""
    pytest.importorskip("rclpy")
    failures = import_blocked(["modquad_opt.ros.planner_node", "modquad_sim.conversions"])
    assert set(failures) == {"modquad_opt.ros.planner_node", "modquad_sim.conversions"}
    assert all("blocked" in trace for trace in failures.values())


# ---------------------------------------------------------------- the package graph


def imported_modquad_packages(path: Path) -> set[str]:
    """Top-level modquad Python packages named by any import statement of a file (any depth)."""
    return imported_names(path) & set(PACKAGES)


def package_files(package: str) -> list[Path]:
    """Every Python file of a package: its modules and its tests (setup.py included)."""
    return sorted((REPO / "src" / package).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_no_file_of_a_package_imports_a_package_it_must_not(package):
    files = package_files(package)
    assert any(path.parent.name == "test" for path in files), f"{package} has no tests"
    wrong = {}
    for path in files:
        extra = imported_modquad_packages(path) - ALLOWED[package] - {package}
        if extra:
            wrong[str(path.relative_to(REPO))] = sorted(extra)
    assert not wrong, f"{package} may import only {sorted(ALLOWED[package])}: {wrong}"


def test_the_shared_model_draws_nothing():
    """modquad_common's modules import no plotting library: figures live with their data (the
    layout drawing in modquad_opt.plot), so a vehicle's controller never installs matplotlib.
    """
    modules = sorted((REPO / "src" / "modquad_common" / "modquad_common").rglob("*.py"))
    assert modules
    drawing = [str(p.relative_to(REPO)) for p in modules if "matplotlib" in imported_names(p)]
    assert not drawing, f"modquad_common modules that import matplotlib: {drawing}"


def test_the_graph_check_can_fail(tmp_path):
    """The reader sees module-level, lazy and relative-free imports of a sibling."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import numpy\nfrom modquad_common.geometry import skew\n"
        "def f():\n    from modquad_sim.dynamics import StructureBody\n"
        "    import modquad_opt.planner\n"
    )
    assert imported_modquad_packages(sample) == {"modquad_common", "modquad_sim", "modquad_opt"}


@pytest.mark.parametrize("package", SIBLINGS)
def test_every_core_imports_with_its_siblings_unimportable(package):
    """E.g. a controller on a real vehicle installs neither the simulator nor the planner."""
    others = [p for p in (*SIBLINGS, "modquad_bringup") if p != package]
    cores = [m for m in core_modules() if m.partition(".")[0] == package]
    assert cores
    failures = import_blocked(cores, "|".join([ROS_NAMES, *others]))
    assert not failures, f"{package} cores that need {others}:\n" + "\n".join(
        f"{module}:\n{trace}" for module, trace in failures.items()
    )
    # the blocker is active: a module of bringup (which needs all three) is refused
    refused = import_blocked(["modquad_bringup.runner_cli"], "|".join([ROS_NAMES, package]))
    assert (
        set(refused) == {"modquad_bringup.runner_cli"}
        and "blocked" in refused["modquad_bringup.runner_cli"]
    )
