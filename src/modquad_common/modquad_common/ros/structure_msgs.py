"""Conversions between the shared structure model and modquad_msgs (the only place): modules
and FlightStructure messages, both ways.

Messages use 1-based AIM entries in a flat row-major ``int32[]`` (length 4 n), positions as
geometry_msgs/Point in the structure frame (m) and J_S as a row-major ``float64[9]`` (kg m^2);
the core uses an (n, 4) int array, (n, 3) float arrays and a (3, 3) matrix. Every message ->
core conversion validates and raises a named :class:`~modquad_common.errors.ModquadError`.
The figures of a structure message (fitness, ...) are the planner's: modquad_opt computes them
and hands them to :func:`flight_structure_msg`.
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
import numpy as np

from modquad_common.errors import InvalidModuleError, StructureError
from modquad_common.inventory import check_module_count, make_module, Module, validate_modules
from modquad_common.limits import check_module_size
from modquad_common.structure import FlightStructure
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import Module as ModuleMsg

#: Largest difference, m, accepted between a message's positions and those rebuilt from its AIM.
POSITION_TOLERANCE = 1e-6
#: Frame of FlightStructure messages (origin at the mass centre).
STRUCTURE_FRAME = "structure"


class StructureMessageError(StructureError):
    """A FlightStructure message is inconsistent (AIM length, positions that disagree with the
    AIM).
    """


# ------------------------------------------------------------------ modules


def module_to_msg(module: Module) -> ModuleMsg:
    """modquad_msgs/Module of a core module (kg, kg m^2, N)."""
    jx, jy, jz = (float(j) for j in module.inertia)
    return ModuleMsg(
        id=module.id,
        mass=float(module.mass),
        inertia=Vector3(x=jx, y=jy, z=jz),
        max_thrust=float(module.max_thrust),
    )


def modules_to_msgs(modules: Sequence[Module]) -> list[ModuleMsg]:
    """modquad_msgs/Module list of core modules, in the same order."""
    return [module_to_msg(m) for m in modules]


def modules_from_msgs(msgs: Sequence[ModuleMsg]) -> tuple[Module, ...]:
    """Validated core modules of a list of modquad_msgs/Module (the structure order).

    Raises :class:`~modquad_common.errors.InvalidModuleError` naming the module and field for an
    empty id or a NaN/inf/non-positive mass, inertia or max_thrust, and the inventory errors of
    :func:`~modquad_common.inventory.validate_modules` (empty, n < 3, n over the limit, duplicate
    ids).
    """
    check_module_count(len(msgs))  # before any module: a huge request costs nothing more
    modules = []
    for index, msg in enumerate(msgs):
        if not msg.id.strip():
            raise InvalidModuleError(f"modules[{index}]: module id must be a non-empty string")
        inertia = (msg.inertia.x, msg.inertia.y, msg.inertia.z)
        modules.append(make_module(msg.id, msg.mass, inertia, msg.max_thrust))
    return validate_modules(modules)


# ------------------------------------------------------------------ structures


def flight_structure_msg(
    structure: FlightStructure,
    stamp: Time,
    structure_id: str,
    *,
    fitness: float,
    condition_number: float,
    smallest_singular_value: float,
    hover_thrust_margin: float,
    method: str = "",
    seed: int = -1,
) -> FlightStructureMsg:
    """modquad_msgs/FlightStructure of a structure and its figures (fitness, condition number,
    smallest singular value of D_bar, hover thrust margin N: the planner's, given here), the
    ``method`` and ``seed`` that produced it, stamped ``stamp``, frame ``structure``.
    """
    fitness, condition, sigma_min, margin = (
        fitness,
        condition_number,
        smallest_singular_value,
        hover_thrust_margin,
    )
    msg = FlightStructureMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = STRUCTURE_FRAME
    msg.structure_id = structure_id
    msg.modules = modules_to_msgs(structure.modules)
    msg.aim = [int(j) for j in structure.aim.reshape(-1)]
    msg.positions = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in structure.positions]
    msg.module_size = float(structure.module_size)
    msg.fitness = float(fitness)
    msg.condition_number = float(condition)
    msg.smallest_singular_value = float(sigma_min)
    msg.over_actuated = bool(structure.over_actuated)
    msg.hover_thrust_margin = float(margin)
    msg.total_inertia = [float(v) for v in structure.inertia.reshape(-1)]
    msg.method = method
    msg.seed = int(seed)
    return msg


def structure_from_msg(msg: FlightStructureMsg) -> FlightStructure:
    """Rebuild the core structure of a FlightStructure message from its modules, AIM and size.

    The positions of the message must agree with those decoded from the AIM to
    :data:`POSITION_TOLERANCE` m, and ``module_size`` must lie in the named range of
    :func:`~modquad_common.limits.check_module_size` (checked first). Raises a ModquadError
    subclass: a module size out of range, invalid modules, an AIM of the wrong length or not a
    valid tree (:class:`StructureMessageError`, AsymmetricLinkError, ...).
    """
    # The size first: a structure of 100 m or 1e-300 m modules is refused by its range, not by
    # what the fitness or the position check makes of it later.
    module_size = check_module_size(msg.module_size, "module_size", StructureMessageError)
    modules = modules_from_msgs(msg.modules)
    n = len(modules)
    aim = np.asarray(msg.aim, dtype=np.int64)
    if aim.size != 4 * n:
        raise StructureMessageError(
            f"the AIM has {aim.size} entries; {n} modules need 4 n = {4 * n}"
        )
    structure = FlightStructure.from_aim(modules, aim.reshape(n, 4), module_size)
    if len(msg.positions) != n:
        raise StructureMessageError(f"{len(msg.positions)} positions for {n} modules")
    positions = np.array([(p.x, p.y, p.z) for p in msg.positions], dtype=np.float64)
    error = float(np.max(np.abs(positions - structure.positions)))
    if not error <= POSITION_TOLERANCE:
        raise StructureMessageError(
            f"the positions disagree with the AIM by up to {error:.3g} m (tolerance "
            f"{POSITION_TOLERANCE} m)"
        )
    return structure


__all__ = [
    "POSITION_TOLERANCE",
    "STRUCTURE_FRAME",
    "StructureMessageError",
    "flight_structure_msg",
    "module_to_msg",
    "modules_from_msgs",
    "modules_to_msgs",
    "structure_from_msg",
]
