"""A re-plan as a plan result, a file section and text: what the CLI and the node report.

The chosen layout becomes an ordinary :class:`~modquad_opt.planner.PlanResult` (method
``"reconfigure"``), so it is saved, plotted and flown like any plan; the structure file gains a
``reconfiguration`` section (schema in :func:`reconfiguration_document`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from modquad_common.structure import FlightStructure
from modquad_opt.planner import plan_result_for, PlannerSettings, PlanResult
from modquad_opt.replan_settings import REPLAN_METHOD

from .replan import FrontPoint, Reconfiguration


def _number(value: float) -> Any:
    return float(value) if math.isfinite(value) else ("-inf" if value < 0 else "inf")


def plan_result(result: Reconfiguration, settings: PlannerSettings, seed: int) -> PlanResult:
    """The chosen layout as a PlanResult, every figure from the reference forms (SVD, pinv);
    ``evaluations`` is the number of layouts the re-planner scored.
    """
    current = result.current
    structure = FlightStructure(result.modules, result.chosen.cells, current.module_size)
    used = dataclasses.replace(
        settings,
        method=REPLAN_METHOD,
        module_size=current.module_size,
        lambda1=result.settings.lambda1,
        lambda2=result.settings.lambda2,
        lambda3=0.0,  # the re-planner has no hover-energy term
    )
    return plan_result_for(
        structure,
        used,
        seed,
        evaluations=result.evaluations,
        generations=len(result.front),
        wall_time=result.wall_time,
        stopped_by=result.stopped_by,
        best_fitness_history=tuple(p.fitness for p in result.front),
        best_cells_history=tuple(p.cells for p in result.front),
    )


def _point(point: FrontPoint) -> dict[str, Any]:
    return {
        "max_moves": int(point.max_moves),
        "moves": int(point.moves),
        "fitness": _number(point.fitness),
        "hover_thrust_margin": _number(point.hover_margin),
        "cells": np.asarray(point.cells).tolist(),
    }


def reconfiguration_document(result: Reconfiguration) -> dict[str, Any]:
    """The ``reconfiguration`` section of a structure file.

    Keys: ``current_modules`` (ids) and ``current_cells`` (the frame), ``common`` / ``new`` /
    ``removed`` / ``passive`` / ``moved`` (ids), ``moves``, ``max_moves`` (null = unlimited),
    ``scratch`` and ``pareto_front`` (points: max_moves, moves, fitness, hover_thrust_margin, cells
    in the current frame, rows in the new inventory's order), ``docking_sequence`` (steps: kind,
    module, from_cell, to_cell, fitness, hover_thrust_margin, over_actuated, hover_feasible,
    parking), ``sequence_lower_bound``, ``sequence_minimal``, ``sequence_exact``,
    ``worst_step_margin``, ``infeasible_steps`` (1-based), ``wall_time`` (s).
    """
    sequence = result.sequence
    return {
        "current_modules": [m.id for m in result.current.modules],
        "current_cells": result.current.cells.tolist(),
        "common": list(result.common_ids),
        "new": list(result.new_ids),
        "removed": list(result.removed_ids),
        "passive": list(result.passive_ids),
        "moved": list(result.moved_ids()),
        "moves": int(result.chosen.moves),
        "max_moves": result.settings.max_moves,
        "target_cells": result.chosen.cells.tolist(),
        "scratch": _point(result.scratch),
        "pareto_front": [_point(p) for p in result.front],
        "docking_sequence": [
            {
                "kind": s.kind,
                "module": s.module_id,
                "from_cell": list(s.from_cell) if s.from_cell is not None else None,
                "to_cell": list(s.to_cell) if s.to_cell is not None else None,
                "fitness": _number(s.fitness),
                "hover_thrust_margin": _number(s.hover_margin),
                "over_actuated": s.over_actuated,
                "hover_feasible": s.hover_feasible,
                "parking": s.parking,
            }
            for s in sequence.steps
        ],
        "sequence_lower_bound": sequence.lower_bound,
        "sequence_minimal": sequence.minimal,
        "sequence_exact": sequence.exact,
        "worst_step_margin": _number(sequence.worst_margin),
        "infeasible_steps": list(sequence.infeasible_steps),
        "wall_time": result.wall_time,
    }


def reconfiguration_summary(result: Reconfiguration) -> str:
    """Pareto table, the chosen layout's moves and the docking sequence, as text."""
    seq = result.sequence
    lines = [
        f"re-planned from {result.current.n} modules: {len(result.common_ids)} kept, "
        f"{len(result.new_ids)} new ({', '.join(result.new_ids) or '-'}), "
        f"{len(result.removed_ids)} removed ({', '.join(result.removed_ids) or '-'}), "
        f"{len(result.passive_ids)} passive ({', '.join(result.passive_ids) or '-'})",
        f"from scratch{' (passive modules in place)' if result.passive_ids else ''}: fitness "
        f"{result.scratch.fitness:.6g} with {result.scratch.moves} moves",
        "Pareto front (moves -> best fitness, hover margin):",
        "  moves  fitness        margin (N)",
    ]
    for p in result.front:
        mark = "  <- chosen" if p is result.chosen else ""
        lines.append(f"  {p.moves:5d}  {p.fitness:<13.6g}  {p.hover_margin:8.2f}{mark}")
    limit = result.settings.max_moves
    lines.append(
        f"chosen: {result.chosen.moves} moves (max {'unlimited' if limit is None else limit}), "
        f"fitness {result.chosen.fitness:.6g}; moved: {', '.join(result.moved_ids()) or '-'}"
    )
    quality = "minimal" if seq.minimal else f"not proven minimal (lower bound {seq.lower_bound})"
    lines.append(
        f"docking sequence: {len(seq.steps)} steps, {quality}, worst-step hover margin "
        f"{seq.worst_margin:.2f} N; steps that cannot hover: "
        f"{', '.join(map(str, seq.infeasible_steps)) or 'none'}"
    )
    for k, s in enumerate(seq.steps, start=1):
        where = {
            "drop": f"drop from {s.from_cell}",
            "move": f"{s.from_cell} -> {s.to_cell}",
            "dock": f"dock at {s.to_cell}",
        }[s.kind]
        park = " (parking)" if s.parking else ""
        lines.append(
            f"  {k:3d}. {s.kind:4s} {s.module_id:>6s}  {where}{park}  fitness {s.fitness:.5g}  "
            f"margin {s.hover_margin:.2f} N"
        )
    return "\n".join(lines)
