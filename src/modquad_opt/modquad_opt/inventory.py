"""Module inventories: the modules a structure is built from, their validation and YAML files.

A module is a quadcopter in a cubic docking frame of side ``l`` (the module size) on a 2-DoF
passive gimbal, possibly carrying equipment under the frame. Masses are in kg, principal moments
of inertia about the module centre in kg m^2 (frame axes = structure axes), thrust in N.

Inventory YAML schema (see ``share/modquad_opt/inventories/*.yaml``)::

    name: case1                # optional
    description: free text     # optional
    modules:
      - {id: m01, mass: 2.31, inertia: [0.043, 0.043, 0.031], max_thrust: 60.0}
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import yaml

from modquad_common.errors import ModquadError

from .errors import (
    DuplicateModuleIdError,
    InvalidModuleError,
    InventoryError,
    InventoryFileError,
    TooFewModulesError,
    TooManyModulesError,
)

#: Fewer than three modules are always collinear, hence under-actuated in roll/pitch/yaw.
MIN_MODULES = 3
#: Largest inventory the planner accepts. Above it the GA population arrays (P x n x 2) and the
#: per-generation time grow past what online re-planning on a 2-core machine can sustain.
MAX_MODULES = 100


@dataclass(frozen=True)
class Module:
    """One modular quadcopter.

    Attributes
    ----------
    id : str
        Unique name of the module (e.g. ``"m07"``).
    mass : float
        Mass including equipment, kg.
    inertia : tuple[float, float, float]
        Principal moments (Jx, Jy, Jz) about the module centre in the module (= structure) axes,
        kg m^2. All must be > 0.
    max_thrust : float
        Largest thrust the module's quadcopter can produce, N.
    """

    id: str
    mass: float
    inertia: tuple[float, float, float]
    max_thrust: float


def _positive_finite(value: object, what: str) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidModuleError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InvalidModuleError(f"{what} must be finite, got {number}")
    if number <= 0.0:
        raise InvalidModuleError(f"{what} must be > 0, got {number}")
    return number


def make_module(module_id: object, mass: object, inertia: object, max_thrust: object) -> Module:
    """Build a validated :class:`Module`; raises :class:`InvalidModuleError` with the field name."""
    if not isinstance(module_id, str) or not module_id.strip():
        raise InvalidModuleError(f"module id must be a non-empty string, got {module_id!r}")
    name = f"module {module_id!r}"
    try:
        moments = list(inertia)  # type: ignore[call-overload]
    except TypeError:
        raise InvalidModuleError(f"{name}: inertia must be a list [Jx, Jy, Jz], got {inertia!r}") from None
    if len(moments) != 3:
        raise InvalidModuleError(f"{name}: inertia must have 3 principal moments, got {len(moments)}")
    return Module(
        id=module_id,
        mass=_positive_finite(mass, f"{name}: mass"),
        inertia=tuple(_positive_finite(j, f"{name}: inertia[{k}]") for k, j in enumerate(moments)),  # type: ignore[arg-type]
        max_thrust=_positive_finite(max_thrust, f"{name}: max_thrust"),
    )


def validate_modules(modules: Sequence[Module]) -> tuple[Module, ...]:
    """Check an inventory as a whole: size within [MIN_MODULES, MAX_MODULES], unique ids, each
    module valid. Returns the modules as a tuple (the structure order)."""
    modules = tuple(modules)
    if len(modules) == 0:
        raise TooFewModulesError("the inventory is empty: at least 3 modules are needed")
    if len(modules) < MIN_MODULES:
        raise TooFewModulesError(
            f"{len(modules)} module(s) given: fewer than {MIN_MODULES} modules always lie on one line, "
            "so no layout of them can be over-actuated"
        )
    if len(modules) > MAX_MODULES:
        raise TooManyModulesError(f"{len(modules)} modules given; the planner supports at most {MAX_MODULES}")
    seen: set[str] = set()
    for module in modules:
        checked = make_module(module.id, module.mass, module.inertia, module.max_thrust)
        if checked.id in seen:
            raise DuplicateModuleIdError(f"duplicate module id {checked.id!r}")
        seen.add(checked.id)
    return modules


def modules_from_dicts(entries: Iterable[object]) -> tuple[Module, ...]:
    """Modules from a list of mappings with keys id, mass, inertia, max_thrust (validated)."""
    modules = []
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise InventoryFileError(f"modules[{index}] must be a mapping, got {type(entry).__name__}")
        missing = [key for key in ("id", "mass", "inertia", "max_thrust") if key not in entry]
        if missing:
            raise InventoryFileError(f"modules[{index}] lacks {', '.join(missing)}")
        module_id = entry["id"]
        if isinstance(module_id, int) and not isinstance(module_id, bool):
            module_id = str(module_id)
        modules.append(make_module(module_id, entry["mass"], entry["inertia"], entry["max_thrust"]))
    return validate_modules(modules)


def module_to_dict(module: Module) -> dict:
    """The YAML/JSON form of a module (plain floats)."""
    return {
        "id": module.id,
        "mass": float(module.mass),
        "inertia": [float(j) for j in module.inertia],
        "max_thrust": float(module.max_thrust),
    }


def shipped_inventory_dir() -> Path:
    """Directory of the shipped inventories: the installed ``share/modquad_opt/inventories`` when
    the package is installed (ament index), else the source tree's ``inventories/``."""
    source_dir = Path(__file__).resolve().parent.parent / "inventories"
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / "modquad_opt" / "inventories"
        if prefix and candidate.is_dir():
            return candidate
    return source_dir


def shipped_inventory_names() -> list[str]:
    """Names of the shipped inventories (file stems)."""
    directory = shipped_inventory_dir()
    return sorted(p.stem for p in directory.glob("*.yaml")) if directory.is_dir() else []


def resolve_inventory_path(name_or_path: str | os.PathLike) -> Path:
    """A shipped inventory name (``case1``) or a path to a YAML file -> the file's path."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_inventory_dir() / f"{path.name}.yaml"
    if path.suffix == "" and shipped.is_file():
        return shipped
    names = ", ".join(shipped_inventory_names()) or "none found"
    raise InventoryFileError(f"no inventory file {str(name_or_path)!r} (shipped inventories: {names})")


def read_text_file(path: Path, error: type[ModquadError]) -> str:
    """The UTF-8 text of a file users hand us (inventories here, structure files in
    :mod:`.structure_file`); an unreadable or non-text file raises ``error`` with the reason."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as failure:
        raise error(f"cannot read {path}: {failure.strerror or failure}") from None
    except UnicodeDecodeError:
        raise error(f"{path} is not a UTF-8 text file") from None


def load_inventory(name_or_path: str | os.PathLike) -> tuple[Module, ...]:
    """Read and validate an inventory YAML file, or a shipped inventory by name."""
    path = resolve_inventory_path(name_or_path)
    text = read_text_file(path, InventoryFileError)
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise InventoryFileError(f"{path} is not valid YAML: {str(error).splitlines()[0]}") from None
    if not isinstance(document, dict) or "modules" not in document:
        raise InventoryFileError(f"{path}: expected a mapping with a 'modules' list")
    entries = document["modules"]
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise InventoryFileError(f"{path}: 'modules' must be a list")
    try:
        return modules_from_dicts(entries)
    except InventoryError as error:
        raise type(error)(f"{path}: {error}") from None
