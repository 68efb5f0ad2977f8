"""Module inventories: the modules a structure is built from, their validation and YAML files.

A module is a quadcopter in a cubic docking frame of side ``l`` (the module size) on a 2-DoF
passive gimbal, possibly carrying equipment under the frame. Masses are in kg, principal moments
of inertia about the module centre in kg m^2 (frame axes = structure axes), thrust in N.

Inventory YAML schema (see ``share/modquad_common/inventories/*.yaml``)::

    name: case1                # optional
    description: free text     # optional
    modules:
      - {id: m01, mass: 2.31, inertia: [0.043, 0.043, 0.031], max_thrust: 60.0}
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import os
from pathlib import Path

import numpy as np

from .bounded_reader import display_path, load_yaml, MAX_INVENTORY_FILE_BYTES, read_text
from .errors import (
    DuplicateModuleIdError,
    InvalidModuleError,
    InventoryError,
    InventoryFileError,
    TooFewModulesError,
    TooManyModulesError,
)
from .limits import check_inertia, check_mass, check_max_thrust, MAX_MODULE_ID_LENGTH, quote
from .share import package_share_dir

#: Fewer than three modules are always collinear, hence under-actuated in roll/pitch/yaw.
MIN_MODULES = 3
#: Largest inventory the planner accepts (issue 11 asks for >= 200). What bounds it is the default
#: optimizer's round: it scores every swap, n (n - 1) / 2 of them (19,900 at n = 200, ~4x that
#: at 400), so time and candidate memory per round grow as n^2 and a re-plan at n = 400 would
#: take ~4x the seconds measured at 200 (``benchmarks/bench_reconfigure.py --scale``). The
#: exhaustive method keeps its own limit (10); the GA's population of 3000 x n x 2 cells is
#: 9.6 MB at n = 200 (int64, arithmetic), not the bound.
MAX_MODULES = 200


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
        Largest thrust the module's quadcopter can produce, N; 0 = a passive module (carried,
        gives no thrust).
    """

    @property
    def passive(self) -> bool:
        """True for a module that gives no thrust (max_thrust 0)."""
        return self.max_thrust == 0.0

    id: str
    mass: float
    inertia: tuple[float, float, float]
    max_thrust: float


def check_module_count(count: int) -> None:
    """Refuse an inventory of fewer than MIN_MODULES or more than MAX_MODULES modules (checked
    before any module is looked at, so a huge list costs nothing).
    """
    if count == 0:
        raise TooFewModulesError("the inventory is empty: at least 3 modules are needed")
    if count < MIN_MODULES:
        raise TooFewModulesError(
            f"{count} module(s) given: fewer than {MIN_MODULES} modules always lie on one line, "
            "so no layout of them can be over-actuated"
        )
    if count > MAX_MODULES:
        raise TooManyModulesError(
            f"{count} modules given; the planner supports at most {MAX_MODULES}"
        )


def check_module_id(module_id: object) -> str:
    """A module id: a non-empty string of at most MAX_MODULE_ID_LENGTH characters."""
    if not isinstance(module_id, str) or not module_id.strip():
        raise InvalidModuleError(f"module id must be a non-empty string, got {quote(module_id)}")
    if len(module_id) > MAX_MODULE_ID_LENGTH:
        raise InvalidModuleError(
            f"module id {quote(module_id)} is longer than {MAX_MODULE_ID_LENGTH} characters"
        )
    return module_id


def make_module(module_id: object, mass: object, inertia: object, max_thrust: object) -> Module:
    """Build a validated :class:`Module`; raises :class:`InvalidModuleError` naming the module
    and field. Mass, inertia and max thrust must lie in the ranges of :mod:`.limits`.
    """
    name = f"module {quote(check_module_id(module_id))}"
    if not isinstance(inertia, (list, tuple, np.ndarray)):
        raise InvalidModuleError(
            f"{name}: inertia must be a list [Jx, Jy, Jz], got {quote(inertia)}"
        )
    if len(inertia) != 3:
        raise InvalidModuleError(
            f"{name}: inertia must have 3 principal moments, got {len(inertia)}"
        )
    moments = tuple(
        check_inertia(j, f"{name}: inertia[{k}]", InvalidModuleError)
        for k, j in enumerate(inertia)
    )
    return Module(
        id=module_id,  # type: ignore[arg-type]
        mass=check_mass(mass, f"{name}: mass", InvalidModuleError),
        inertia=moments,  # type: ignore[arg-type]
        max_thrust=check_max_thrust(max_thrust, f"{name}: max_thrust", InvalidModuleError),
    )


def validate_modules(modules: Sequence[Module]) -> tuple[Module, ...]:
    """Check an inventory as a whole: size within [MIN_MODULES, MAX_MODULES] (first), unique ids,
    each module valid. Returns the modules as a tuple (the structure order).
    """
    modules = tuple(modules)
    check_module_count(len(modules))
    actuated = sum(1 for module in modules if float(module.max_thrust) > 0.0)
    if actuated < MIN_MODULES:
        raise TooFewModulesError(
            f"{actuated} actuated module(s) (max_thrust > 0) given: at least {MIN_MODULES} are "
            "needed for an over-actuated structure; passive modules give no thrust"
        )
    seen: set[str] = set()
    for module in modules:
        checked = make_module(module.id, module.mass, module.inertia, module.max_thrust)
        if checked.id in seen:
            raise DuplicateModuleIdError(f"duplicate module id {quote(checked.id)}")
        seen.add(checked.id)
    return modules


def modules_from_dicts(entries: Iterable[object]) -> tuple[Module, ...]:
    """Modules from a list of mappings with keys id, mass, inertia, max_thrust (validated)."""
    entries = list(entries)
    check_module_count(len(entries))
    modules = []
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise InventoryFileError(
                f"modules[{index}] must be a mapping, got {type(entry).__name__}"
            )
        missing = [key for key in ("id", "mass", "inertia", "max_thrust") if key not in entry]
        if missing:
            raise InventoryFileError(f"modules[{index}] lacks {', '.join(missing)}")
        module_id = entry["id"]
        if isinstance(module_id, int) and not isinstance(module_id, bool):
            # never turned into a string silently: YAML reads id 007 as 7 and 0x10 as 16
            raise InvalidModuleError(
                f'modules[{index}]: module id must be a string (quote it, e.g. id: "m1"), '
                f"got the integer {quote(module_id)}"
            )
        modules.append(
            make_module(module_id, entry["mass"], entry["inertia"], entry["max_thrust"])
        )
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
    """Directory of the shipped inventories: the installed ``share/modquad_common/inventories``
    when the package is installed (ament index), else the source tree's ``inventories/``.
    """
    return package_share_dir(
        "modquad_common", Path(__file__).resolve().parent.parent, "inventories"
    )


def shipped_inventory_names() -> list[str]:
    """Names of the shipped inventories (file stems)."""
    directory = shipped_inventory_dir()
    return sorted(p.stem for p in directory.glob("*.yaml")) if directory.is_dir() else []


def resolve_inventory_path(name_or_path: str | os.PathLike) -> Path:
    """A shipped inventory name (``case1``) or a path to a YAML file -> the file's path."""
    path = Path(name_or_path)
    try:
        if path.is_file():
            return path
        shipped = shipped_inventory_dir() / f"{path.name}.yaml"
        if path.suffix == "" and shipped.is_file():
            return shipped
    except (OSError, ValueError) as error:  # a name too long for the file system, a NUL byte
        raise InventoryFileError(
            f"cannot read inventory {quote(str(name_or_path))}: {error}"
        ) from None
    names = ", ".join(shipped_inventory_names()) or "none found"
    raise InventoryFileError(
        f"no inventory file {quote(str(name_or_path))} (shipped inventories: {names})"
    )


def load_inventory(name_or_path: str | os.PathLike) -> tuple[Module, ...]:
    """Read and validate an inventory YAML file, or a shipped inventory by name."""
    path = resolve_inventory_path(name_or_path)
    text = read_text(path, InventoryFileError, MAX_INVENTORY_FILE_BYTES)
    shown = display_path(path)
    return inventory_from_document(load_yaml(text, shown, InventoryFileError), shown)


def inventory_from_document(document: object, shown: str) -> tuple[Module, ...]:
    """The validated modules of a parsed inventory document (``shown`` names it in errors)."""
    if not isinstance(document, dict) or "modules" not in document:
        raise InventoryFileError(f"{shown}: expected a mapping with a 'modules' list")
    entries = document["modules"]
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise InventoryFileError(f"{shown}: 'modules' must be a list")
    try:
        return modules_from_dicts(entries)
    except InventoryError as error:
        raise type(error)(f"{shown}: {error}") from None
