"""Structure files: a planned structure and its statistics as JSON or YAML, and back.

File schema (keys; lengths in m, masses kg, inertias kg m^2, thrust N, times s)::

    modules: [{id, mass, inertia: [Jx, Jy, Jz], max_thrust}, ...]   # structure order
    aim: n x 4 list, 1-based module numbers, 0 = free face (canonical: BFS from module 1)
    cells: n x 2 grid cells (module 1 at [0, 0]);  positions: n x 3 d_i about the mass centre
    fitness, condition_number, smallest_singular_value, over_actuated,
    hover_thrust_margin, hover_thrusts, total_inertia (3 x 3 J_S),
    lambda1, lambda2, module_size, method, seed, evaluations, generations, wall_time, stopped_by,
    best_fitness_per_generation: [...], best_cells_per_generation: [[n x 2], ...]

Non-finite numbers (the -inf fitness of collinear layouts) are written as the strings "-inf" /
"inf" in JSON (standard JSON has no infinity) and as YAML's -.inf.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from modquad_common.bounded_reader import (
    display_path,
    load_json,
    load_yaml,
    MAX_INVENTORY_FILE_BYTES,
    MAX_STRUCTURE_FILE_BYTES,
    read_text,
)
from modquad_common.errors import InventoryFileError, ModquadError, StructureError
from modquad_common.inventory import (
    inventory_from_document,
    Module,
    module_to_dict,
    modules_from_dicts,
)
from modquad_common.limits import check_lambda, check_module_size
from modquad_common.structure import FlightStructure

from .planner import PlanResult


class StructureFileError(StructureError):
    """A structure file is missing, unreadable, malformed or inconsistent."""


def _number(value: float) -> Any:
    return float(value) if math.isfinite(value) else ("-inf" if value < 0 else "inf")


#: Most layouts of the best-so-far history a file keeps (the fitness history is kept whole): at
#: n = 150 a full history of 1150 rounds was 4.4 MB, over what ``--from`` reads.
MAX_CELLS_HISTORY = 64


def _thinned_history(history: tuple[np.ndarray, ...]) -> tuple[list[int], list[Any]]:
    """The generations where the best layout changed (0 and the last always), at most
    :data:`MAX_CELLS_HISTORY` of them evenly spread, and those layouts.
    """
    if not history:
        return [], []
    changes = [0] + [
        k for k in range(1, len(history)) if not np.array_equal(history[k], history[k - 1])
    ]
    if changes[-1] != len(history) - 1:
        changes.append(len(history) - 1)
    if len(changes) > MAX_CELLS_HISTORY:
        picks = np.unique(np.linspace(0, len(changes) - 1, MAX_CELLS_HISTORY).round().astype(int))
        changes = [changes[k] for k in picks]
    return changes, [np.asarray(history[k]).tolist() for k in changes]


def result_document(result: PlanResult) -> dict[str, Any]:
    """The file form of a plan result (plain lists, floats and strings).

    The fitness after every generation is kept; the layouts only at the generations where the
    best changed, thinned to :data:`MAX_CELLS_HISTORY` (``best_cells_generations`` says which
    generation each of ``best_cells_per_generation`` belongs to), so a file stays far below the
    size ``load_structure_file`` accepts.
    """
    generations, layouts = _thinned_history(result.best_cells_history)
    s = result.structure
    return {
        "modules": [module_to_dict(m) for m in s.modules],
        "aim": s.aim.tolist(),
        "cells": s.cells.tolist(),
        "positions": np.round(s.positions, 12).tolist(),
        "fitness": _number(result.fitness),
        "condition_number": _number(result.condition),
        "smallest_singular_value": float(result.sigma_min),
        "over_actuated": bool(s.over_actuated),
        "hover_thrust_margin": float(result.hover_margin),
        "hover_thrusts": [float(t) for t in result.hover_thrusts],
        "total_inertia": s.inertia.tolist(),
        "total_mass": s.total_mass,
        "lambda1": result.settings.lambda1,
        "lambda2": result.settings.lambda2,
        "lambda3": result.settings.lambda3,
        "module_size": s.module_size,
        "method": result.settings.method,
        "hover_constraint": result.settings.hover_constraint,
        "seed": result.seed,
        "evaluations": result.evaluations,
        "generations": result.generations,
        "wall_time": result.wall_time,
        "stopped_by": str(result.stopped_by),
        "best_fitness_per_generation": [_number(f) for f in result.best_fitness_history],
        "best_cells_generations": generations,
        "best_cells_per_generation": layouts,
        # the exact method's certified bound (null for the heuristics)
        "upper_bound": None if math.isnan(result.upper_bound) else _number(result.upper_bound),
    }


def _read_document(path: Path, max_bytes: int) -> Any:
    """The parsed JSON (``.json``) or YAML document of ``path``, read within the bounds of
    :mod:`modquad_common.bounded_reader` (regular file, ``max_bytes``, nesting, aliases, digits).
    """
    shown = display_path(path)
    text = read_text(path, StructureFileError, max_bytes)
    if _format(path) == "json":
        return load_json(text, shown, StructureFileError)
    return load_yaml(text, shown, StructureFileError)


def load_structure_or_inventory(path: str | Path) -> FlightStructure | tuple[Module, ...]:
    """A flyable file: a structure file (a mapping with ``aim``) or an inventory, read once.

    Returns the structure of a structure file, or the modules of an inventory. The file is read
    and parsed once, within the structure-file bounds (:data:`MAX_STRUCTURE_FILE_BYTES`); a
    document without ``aim`` must also fit the inventory bound
    (:data:`~modquad_common.bounded_reader.MAX_INVENTORY_FILE_BYTES`). Raises
    :class:`StructureFileError` or an inventory error with the reason.
    """
    path = Path(path)
    shown = display_path(path)
    if path.suffix.lower() not in (".json", ".yaml", ".yml"):
        raise StructureFileError(
            f"{shown}: a structure file or inventory ends in .json, .yaml or .yml"
        )
    document = _read_document(path, MAX_STRUCTURE_FILE_BYTES)
    if isinstance(document, dict) and "aim" in document:
        return structure_from_document(document, shown)
    if path.stat().st_size > MAX_INVENTORY_FILE_BYTES:
        raise InventoryFileError(
            f"{shown} is no structure file (no 'aim') and larger than the inventory limit of "
            f"{MAX_INVENTORY_FILE_BYTES} bytes"
        )
    return inventory_from_document(document, shown)


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    raise StructureFileError(f"{display_path(path)}: structure files end in .json, .yaml or .yml")


def save_result(result: PlanResult, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Write ``result`` to ``path`` (.json / .yaml), with the sections of ``extra`` (e.g. the
    ``reconfiguration`` of a re-plan) appended; returns the path.
    """
    path = Path(path)
    document = result_document(result)
    document.update(extra or {})
    if _format(path) == "json":
        text = json.dumps(document, indent=1) + "\n"
    else:
        document = {k: (float(v) if v in ("-inf", "inf") else v) for k, v in document.items()}
        document["best_fitness_per_generation"] = [
            float(v) if isinstance(v, str) else v for v in document["best_fitness_per_generation"]
        ]
        text = yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=120)
    if len(text.encode("utf-8")) > MAX_STRUCTURE_FILE_BYTES:
        raise StructureFileError(
            f"{display_path(path)}: the plan would take {len(text.encode('utf-8'))} bytes, more "
            f"than the {MAX_STRUCTURE_FILE_BYTES} a structure file may have (--from could not "
            "read it); not written"
        )
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as error:
        reason = error.strerror or error
        raise StructureFileError(f"cannot write {display_path(path)}: {reason}") from None
    return path


#: Largest difference, m, accepted between a file's positions and those decoded from its AIM.
POSITION_TOLERANCE = 1e-6


def _aim_array(aim: Any, n: int) -> np.ndarray:
    """The AIM of a file as an int array, after checking its size (n x 4 entries) so a huge or
    ragged list is refused before numpy copies it.
    """
    if (
        not isinstance(aim, list)
        or len(aim) != n
        or not all(isinstance(row, list) and len(row) == 4 for row in aim)
    ):
        raise StructureFileError(
            f"aim must be an n x 4 list of module numbers for the {n} modules"
        )
    if not all(
        isinstance(j, int) and not isinstance(j, bool) and 0 <= j <= n for row in aim for j in row
    ):  # checked before numpy: an entry of 10**30 is refused here, not by an OverflowError
        raise StructureFileError(f"aim entries must be integers 0 (free face) .. {n} (module)")
    return np.asarray(aim, dtype=np.int64)


def load_structure_file(path: str | Path) -> tuple[FlightStructure, dict[str, Any]]:
    """Read a structure file written by :func:`save_result` (or by hand: ``modules``, ``aim`` and
    ``module_size`` are required; ``lambda1``/``lambda2``, when present, must be finite and >= 0).
    The AIM is decoded and, when the file has ``positions``, they must agree with it to
    :data:`POSITION_TOLERANCE` m. The file is read within the bounds of
    :mod:`modquad_common.bounded_reader` (:data:`MAX_STRUCTURE_FILE_BYTES`, regular file,
    nesting, aliases, integer digits). Returns the structure and the whole document.
    """
    path = Path(path)
    document = _read_document(path, MAX_STRUCTURE_FILE_BYTES)
    return structure_from_document(document, display_path(path)), document


def structure_from_document(document: Any, shown: str) -> FlightStructure:
    """The structure of a parsed structure-file document (see :func:`load_structure_file`);
    ``shown`` names the file in errors.
    """
    if not isinstance(document, dict):
        raise StructureFileError(f"{shown}: expected a mapping")
    missing = [key for key in ("modules", "aim", "module_size") if key not in document]
    if missing:
        raise StructureFileError(f"{shown}: missing {', '.join(missing)}")
    try:
        modules = modules_from_dicts(document["modules"] or [])
        module_size = check_module_size(document["module_size"], "module_size", StructureFileError)
        aim = _aim_array(document["aim"], len(modules))
        structure = FlightStructure.from_aim(modules, aim, module_size)
    except (ModquadError, TypeError, ValueError) as error:
        raise StructureFileError(f"{shown}: {error}") from None
    for key in ("lambda1", "lambda2", "lambda3"):
        default = 0.0 if key == "lambda3" else 1.0
        check_lambda(document.get(key, default), f"{shown}: {key}", StructureFileError)
    if "positions" in document:
        rows = document["positions"]
        if not (
            isinstance(rows, list)
            and len(rows) == structure.n
            and all(isinstance(row, list) and len(row) == 3 for row in rows)
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool)
                for row in rows
                for v in row
            )
        ):
            raise StructureFileError(f"{shown}: positions must be an n x 3 list of numbers")
        positions = np.asarray(rows, dtype=np.float64)
        if positions.shape != structure.positions.shape or not np.allclose(
            positions, structure.positions, atol=POSITION_TOLERANCE
        ):
            raise StructureFileError(f"{shown}: positions do not match the AIM")
    return structure
