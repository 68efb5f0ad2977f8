"""What ``ros2_ws/bootstrap.sh`` installs and builds: exactly the lock, and only the interface
code the project uses.

* The lock (``requirements.txt``) is the dependency closure of ``requirements.in`` over the
  installed distributions' metadata: nothing pinned that no requirement needs, nothing needed
  left unpinned (the bootstrap installs it with ``pip --no-deps``), and the venv holds the pinned
  versions; ``pip check`` agrees.
* ``modquad_msgs`` is built with the C and Python generators only (its CMakeLists.txt drops the
  C++ ones): no C++ library or header is installed, rclpy serialises its messages through the C
  type support, rosbags decodes the same bytes from the .msg definitions, and the type hash a bag
  records is the one the build generated.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
from pathlib import Path
import re
import subprocess
import sys

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
import pytest

REPO = Path(__file__).resolve().parent.parent
LOCK = REPO / "ros2_ws" / "requirements.txt"
REQUIREMENTS_IN = REPO / "ros2_ws" / "requirements.in"
#: What the lock leaves to the venv itself (pip comes with it, never pinned).
UNPINNED = {"pip"}


def requirement_lines(path: Path) -> list[str]:
    lines = (line.partition("#")[0].strip() for line in path.read_text().splitlines())
    return [line for line in lines if line]


def applies(requirement: Requirement, extras: set[str]) -> bool:
    """Whether a requirement applies on this Python with the extras asked for."""
    if requirement.marker is None:
        return True
    environment = default_environment()
    return any(
        requirement.marker.evaluate({**environment, "extra": extra}) for extra in extras | {""}
    )


def lock_pins() -> dict[str, str]:
    """``{canonical name: version}`` of the lock's lines that apply on this Python."""
    pins = {}
    for line in requirement_lines(LOCK):
        requirement = Requirement(line)
        if not applies(requirement, set()):
            continue
        (spec,) = requirement.specifier
        assert spec.operator == "==", f"lock line {line!r} is not an exact pin"
        pins[canonicalize_name(requirement.name)] = spec.version
    return pins


def installed() -> dict[str, importlib.metadata.Distribution]:
    return {canonicalize_name(d.metadata["Name"]): d for d in importlib.metadata.distributions()}


def closure(roots: list[str], dists: dict[str, importlib.metadata.Distribution]) -> set[str]:
    """Canonical names of the distributions ``roots`` need, following installed metadata."""
    needed: dict[str, set[str]] = {}
    stack = []
    for line in roots:
        requirement = Requirement(line)
        if applies(requirement, set()):
            stack.append((canonicalize_name(requirement.name), set(requirement.extras)))
    while stack:
        name, extras = stack.pop()
        if name in needed and extras <= needed[name]:
            continue
        needed.setdefault(name, set()).update(extras)
        assert name in dists, f"{name} is needed but not installed: run bash ros2_ws/bootstrap.sh"
        for text in dists[name].requires or []:
            requirement = Requirement(text)
            if applies(requirement, needed[name]):
                stack.append((canonicalize_name(requirement.name), set(requirement.extras)))
    return set(needed)


def test_lock_is_exactly_the_closure_of_the_requirements():
    pins = lock_pins()
    needed = closure(requirement_lines(REQUIREMENTS_IN), installed()) - UNPINNED
    assert sorted(set(pins) - needed) == [], "pinned but needed by nothing in requirements.in"
    assert sorted(needed - set(pins)) == [], "needed but not pinned (pip --no-deps skips it)"


def test_the_venv_holds_the_pinned_versions():
    dists = installed()
    wrong = {
        name: (version, dists[name].version if name in dists else None)
        for name, version in lock_pins().items()
        if name not in dists or dists[name].version != version
    }
    assert wrong == {}, "lock pin vs installed (re-run bash ros2_ws/bootstrap.sh)"


def test_pip_check_finds_every_declared_dependency_met():
    result = subprocess.run(
        [sys.executable, "-m", "pip", "check", "--disable-pip-version-check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr


# ---------------------------------------------------------------- the interface package


def msgs_prefix() -> Path:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (Path(prefix) / "share" / "modquad_msgs" / "package.xml").is_file():
            return Path(prefix)
    pytest.skip("modquad_msgs is not installed: run bash ros2_ws/bootstrap.sh, source env.sh")


def test_interfaces_are_built_for_c_and_python_only():
    prefix = msgs_prefix()
    libraries = sorted(p.name for p in (prefix / "lib").glob("libmodquad_msgs__*.so"))
    assert libraries == [
        "libmodquad_msgs__rosidl_generator_c.so",
        "libmodquad_msgs__rosidl_generator_py.so",
        "libmodquad_msgs__rosidl_typesupport_c.so",
        "libmodquad_msgs__rosidl_typesupport_fastrtps_c.so",
        "libmodquad_msgs__rosidl_typesupport_introspection_c.so",
    ]
    headers = [p.name for p in (prefix / "include").rglob("*.hpp")]
    assert headers == [], f"C++ headers generated: {headers[:5]}"


def test_rclpy_bytes_decode_with_rosbags_and_the_bag_hash_is_the_built_one():
    from rclpy.serialization import serialize_message
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    from modquad_msgs.msg import ModuleStateArray
    from modquad_sim.bag_io import MessageTypes

    msgs_prefix()
    typename = "modquad_msgs/msg/ModuleStateArray"
    msg = ModuleStateArray(structure_id="s1")
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 250_000_000
    msg.header.frame_id = "structure"
    msg.tilt, msg.twist = [0.1, -0.2, 0.0], [0.0, 0.5, 1.5]
    msg.thrust, msg.available_max_thrust = [10.0, 20.5, 30.25], [40.0, 40.0, 0.0]
    msg.health = [0, 0, 2]
    raw = serialize_message(msg)

    definition, rihs01 = MessageTypes().definition(typename)
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(definition, typename))
    decoded = store.deserialize_cdr(raw, typename)
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (3, 250_000_000)
    assert decoded.structure_id == "s1" and decoded.header.frame_id == "structure"
    assert decoded.thrust.tolist() == [10.0, 20.5, 30.25]
    assert decoded.available_max_thrust.tolist() == [40.0, 40.0, 0.0]
    assert decoded.health.tolist() == [0, 0, 2]

    built = json.loads(
        (msgs_prefix() / "share" / "modquad_msgs" / "msg" / "ModuleStateArray.json").read_text()
    )
    hashes = {h["type_name"]: h["hash_string"] for h in built["type_hashes"]}
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", rihs01)
    assert hashes[typename] == rihs01
