"""Conversions between modquad_msgs / visualization_msgs and the planning core: plan results and
re-plans to service replies, structures with the planner's figures, layout markers. Modules and
structures themselves are converted by :mod:`modquad_common.ros.structure_msgs` (shared with the
simulator and the controller).
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from modquad_common.ros.structure_msgs import flight_structure_msg, structure_from_msg
from modquad_common.structure import FlightStructure
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_opt.model.fitness import structure_fitness
from modquad_opt.planner import PlannerSettings, PlanResult
from modquad_opt.search.optimizer import StopReason

#: Frame and namespace of the layout markers (DESIGN.md: RViz/Foxglove show them without TF).
MARKER_FRAME = "world"
MARKER_NAMESPACE = "layout"
#: Height of a module's cube marker, m (a flat frame: the docking plane is what matters).
_CUBE_HEIGHT_FRACTION = 0.25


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
    of :func:`~modquad_opt.model.fitness.structure_fitness` and the fitness weights ``lambda1``,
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
    return flight_structure_msg(
        structure,
        stamp,
        structure_id,
        fitness=fitness,
        condition_number=condition,
        smallest_singular_value=sigma_min,
        hover_thrust_margin=margin,
        method=method,
        seed=seed,
    )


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
    reply.upper_bound = float(result.upper_bound)
    reply.gap = float(result.gap)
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
        upper_bound=float(reply.upper_bound),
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
    action result (``replan`` is a :class:`~modquad_opt.reconfigure.replan.Reconfiguration`); the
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
