"""Conversions between modquad_msgs / visualization_msgs and the planning core (the only place).

Messages use 1-based AIM entries in a flat row-major ``int32[]`` (length 4 n), positions as
geometry_msgs/Point in the structure frame (m) and J_S as a row-major ``float64[9]`` (kg m^2);
the core uses an (n, 4) int array, (n, 3) float arrays and a (3, 3) matrix. Every message ->
core conversion validates and raises a named :class:`~modquad_opt.errors.ModquadError`.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import Module as ModuleMsg

from .errors import InvalidModuleError, StructureError
from .fitness import structure_fitness
from .inventory import check_module_count, make_module, Module, validate_modules
from .optimizer import StopReason
from .planner import PlannerSettings, PlanResult
from .structure import FlightStructure

#: Largest difference, m, accepted between a message's positions and those rebuilt from its AIM.
POSITION_TOLERANCE = 1e-6
#: Frame of FlightStructure messages (origin at the mass centre).
STRUCTURE_FRAME = "structure"
#: Frame and namespace of the layout markers (DESIGN.md: RViz/Foxglove show them without TF).
MARKER_FRAME = "world"
MARKER_NAMESPACE = "layout"
#: Height of a module's cube marker, m (a flat frame: the docking plane is what matters).
_CUBE_HEIGHT_FRACTION = 0.25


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

    Raises :class:`~modquad_opt.errors.InvalidModuleError` naming the module and field for an
    empty id or a NaN/inf/non-positive mass, inertia or max_thrust, and the inventory errors of
    :func:`~modquad_opt.inventory.validate_modules` (empty, n < 3, n over the limit, duplicate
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


def structure_to_msg(
    source: PlanResult | FlightStructure,
    stamp: Time,
    structure_id: str,
    *,
    lambda1: float | None = None,
    lambda2: float | None = None,
    lambda3: float = 0.0,
    method: str = "",
    seed: int = -1,
) -> FlightStructureMsg:
    """modquad_msgs/FlightStructure of a plan result or of a bare structure.

    For a :class:`PlanResult` the figures, method and seed are the result's own (``lambda1``,
    ``lambda2``, ``method`` and ``seed`` must then be left out). For a :class:`FlightStructure`
    (e.g. loaded from a structure file) the figures are computed here with the reference forms
    of :func:`~modquad_opt.fitness.structure_fitness` and the fitness weights ``lambda1``,
    ``lambda2`` (both required); ``method`` / ``seed`` describe where it came from.
    """
    if isinstance(source, PlanResult):
        if lambda1 is not None or lambda2 is not None or method or seed != -1:
            raise TypeError("a PlanResult carries its own weights, method and seed")
        structure = source.structure
        fitness, condition, sigma_min, margin = (
            source.fitness,
            source.condition,
            source.sigma_min,
            source.hover_margin,
        )
        method, seed = source.settings.method, int(source.seed)
    else:
        if lambda1 is None or lambda2 is None:
            raise TypeError("lambda1 and lambda2 are needed to evaluate a bare FlightStructure")
        structure = source
        reference = structure_fitness(structure, lambda1, lambda2, lambda3)
        fitness, condition, sigma_min, margin = (
            reference.fitness,
            reference.condition,
            reference.sigma_min,
            reference.hover_margin,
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
    :data:`POSITION_TOLERANCE` m. Raises a ModquadError subclass: invalid modules, an AIM of the
    wrong length or not a valid tree (:class:`StructureMessageError`, AsymmetricLinkError, ...).
    """
    modules = modules_from_msgs(msg.modules)
    n = len(modules)
    aim = np.asarray(msg.aim, dtype=np.int64)
    if aim.size != 4 * n:
        raise StructureMessageError(
            f"the AIM has {aim.size} entries; {n} modules need 4 n = {4 * n}"
        )
    if not (math.isfinite(msg.module_size) and msg.module_size > 0):
        raise StructureMessageError(
            f"module_size must be a finite length > 0 m, got {msg.module_size}"
        )
    structure = FlightStructure.from_aim(modules, aim.reshape(n, 4), float(msg.module_size))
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


def fill_plan_reply(reply, result: PlanResult, stamp: Time, structure_id: str):
    """Fill a PlanStructure service response or action result (same fields) from ``result``."""
    reply.success = True
    reply.message = ""
    reply.structure = structure_to_msg(result, stamp, structure_id)
    reply.best_fitness_per_generation = [float(f) for f in result.best_fitness_history]
    reply.evaluations = int(result.evaluations)
    reply.planning_time = float(result.wall_time)
    reply.stopped_by = str(result.stopped_by)
    reply.generations = int(result.generations)
    return reply


def plan_result_from_reply(reply, settings: PlannerSettings) -> PlanResult:
    """A core :class:`PlanResult` of a successful PlanStructure response (or action result).

    The structure is rebuilt and checked with :func:`structure_from_msg`; fitness, condition,
    sigma_min and hover margin are the node's; the per-module hover thrusts are recomputed with
    the reference form (they are not in the message). ``settings`` are the requested ones with
    the method, seed and module size the node actually used. The message does not carry the
    per-generation layouts: the layout history is the final layout only.
    """
    msg = reply.structure
    structure = structure_from_msg(msg)
    used = PlannerSettings(
        method=msg.method,
        seed=int(msg.seed) if msg.seed >= 0 else None,
        module_size=structure.module_size,
        lambda1=settings.lambda1,
        lambda2=settings.lambda2,
        lambda3=settings.lambda3,
        time_limit=settings.time_limit,
        hover_constraint=settings.hover_constraint,
    )
    reference = structure_fitness(structure, used.lambda1, used.lambda2, used.lambda3)
    history = tuple(float(f) for f in reply.best_fitness_per_generation)
    return PlanResult(
        structure=structure,
        fitness=float(msg.fitness),
        condition=float(msg.condition_number),
        sigma_min=float(msg.smallest_singular_value),
        hover_margin=float(msg.hover_thrust_margin),
        hover_thrusts=reference.hover_thrusts,
        settings=used,
        seed=int(msg.seed),
        evaluations=int(reply.evaluations),
        generations=int(reply.generations),
        wall_time=float(reply.planning_time),
        stopped_by=StopReason(reply.stopped_by),
        best_fitness_history=history,
        best_cells_history=(structure.cells,),
    )


# ------------------------------------------------------------------ markers


def _mass_colour(mass: float, lightest: float, heaviest: float) -> ColorRGBA:
    """Blue (lightest) to red (heaviest), linear in mass; grey-blue when all masses are equal."""
    t = 0.0 if heaviest - lightest <= 1e-12 else (mass - lightest) / (heaviest - lightest)
    return ColorRGBA(
        r=float(0.15 + 0.8 * t),
        g=float(0.35 * (1.0 - abs(2.0 * t - 1.0)) + 0.2),
        b=float(0.95 - 0.8 * t),
        a=0.9,
    )


def markers(structure: FlightStructure, stamp: Time, frame_id: str = MARKER_FRAME) -> MarkerArray:
    """The layout as a MarkerArray in ``frame_id`` (namespace ``layout``), centred at the origin.

    First a DELETEALL (so a smaller new layout leaves no stale cubes), then per module i a CUBE
    (id i, side 0.95 ``module_size`` so docked neighbours stay apart, coloured by mass from
    blue = lightest to red = heaviest) at d_i, and its id as TEXT_VIEW_FACING above it
    (id n + i).
    """
    size = float(structure.module_size)  # m
    masses = structure.masses
    lightest, heaviest = float(masses.min()), float(masses.max())
    array = MarkerArray()
    clear = Marker(action=Marker.DELETEALL, ns=MARKER_NAMESPACE)
    clear.header.frame_id = frame_id
    clear.header.stamp = stamp
    array.markers.append(clear)
    n = structure.n
    for i, (module, (x, y, z)) in enumerate(
        zip(structure.modules, structure.positions, strict=True)
    ):
        cube = Marker(ns=MARKER_NAMESPACE, id=i, type=Marker.CUBE, action=Marker.ADD)
        cube.header.frame_id = frame_id
        cube.header.stamp = stamp
        cube.pose.position = Point(x=float(x), y=float(y), z=float(z))
        cube.pose.orientation.w = 1.0
        cube.scale = Vector3(x=0.95 * size, y=0.95 * size, z=_CUBE_HEIGHT_FRACTION * size)
        cube.color = _mass_colour(float(module.mass), lightest, heaviest)
        text = Marker(
            ns=MARKER_NAMESPACE, id=n + i, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD
        )
        text.header.frame_id = frame_id
        text.header.stamp = stamp
        text.pose.position = Point(
            x=float(x), y=float(y), z=float(z) + _CUBE_HEIGHT_FRACTION * size
        )
        text.pose.orientation.w = 1.0
        text.scale.z = 0.3 * size  # text height, m
        text.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        text.text = module.id
        array.markers.extend((cube, text))
    return array


# ------------------------------------------------------------------ re-planning


def fill_replan_reply(reply, replan) -> None:
    """Add a re-plan's Pareto front, docking sequence and moves to a PlanStructure response or
    action result (``replan`` is a :class:`~modquad_opt.reconfigure.Reconfiguration`); the
    structure fields are filled by :func:`fill_plan_reply` from its chosen layout.
    """
    from modquad_msgs.msg import DockingStep as DockingStepMsg
    from modquad_msgs.msg import ParetoPoint as ParetoPointMsg

    reply.pareto_front = [
        ParetoPointMsg(
            max_moves=int(p.max_moves),
            moves=int(p.moves),
            fitness=float(p.fitness),
            hover_margin=float(p.hover_margin),
            cells=[int(v) for v in np.asarray(p.cells).reshape(-1)],
        )
        for p in replan.front
    ]
    reply.docking_sequence = [
        DockingStepMsg(
            kind=s.kind,
            module_id=s.module_id,
            from_cell=[int(v) for v in s.from_cell] if s.from_cell is not None else [],
            to_cell=[int(v) for v in s.to_cell] if s.to_cell is not None else [],
            fitness=float(s.fitness),
            hover_margin=float(s.hover_margin),
            over_actuated=bool(s.over_actuated),
            parking=bool(s.parking),
        )
        for s in replan.sequence.steps
    ]
    reply.moves = int(replan.chosen.moves)
