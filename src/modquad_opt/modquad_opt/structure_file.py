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

from modquad_common.errors import ModquadError
from .errors import StructureError
from .inventory import module_to_dict, modules_from_dicts, read_text_file
from .planner import PlanResult
from .structure import FlightStructure


class StructureFileError(StructureError):
    """A structure file is missing, unreadable, malformed or inconsistent."""


def _number(value: float) -> Any:
    return float(value) if math.isfinite(value) else ("-inf" if value < 0 else "inf")


def result_document(result: PlanResult) -> dict[str, Any]:
    """The file form of a plan result (plain lists, floats and strings)."""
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
        "best_cells_per_generation": [np.asarray(c).tolist() for c in result.best_cells_history],
    }


def is_structure_file(path: Path) -> bool:
    """True when ``path`` is a readable JSON/YAML mapping with an ``aim`` (a structure file, not
    an inventory); anything else (missing, unreadable, not YAML) is False, never an error."""
    if not path.is_file():
        return False
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))  # JSON is YAML too
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(document, dict) and "aim" in document


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    raise StructureFileError(f"{path}: structure files end in .json, .yaml or .yml")


def save_result(result: PlanResult, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (.json / .yaml); returns the path."""
    path = Path(path)
    document = result_document(result)
    if _format(path) == "json":
        text = json.dumps(document, indent=1) + "\n"
    else:
        document = {k: (float(v) if v in ("-inf", "inf") else v) for k, v in document.items()}
        document["best_fitness_per_generation"] = [
            float(v) if isinstance(v, str) else v for v in document["best_fitness_per_generation"]
        ]
        text = yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=120)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as error:
        raise StructureFileError(f"cannot write {path}: {error.strerror or error}") from None
    return path


def load_structure_file(path: str | Path) -> tuple[FlightStructure, dict[str, Any]]:
    """Read a structure file written by :func:`save_result` (or by hand: ``modules``, ``aim`` and
    ``module_size`` are required; ``lambda1``/``lambda2``, when present, must be finite and >= 0).
    The AIM is decoded and, when the file has ``positions``, they must agree with it to 1e-6 m. Returns the structure and the whole document."""
    path = Path(path)
    kind = _format(path)
    text = read_text_file(path, StructureFileError)
    try:
        document = json.loads(text) if kind == "json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as error:
        raise StructureFileError(f"{path} is not valid {kind.upper()}: {str(error).splitlines()[0]}") from None
    if not isinstance(document, dict):
        raise StructureFileError(f"{path}: expected a mapping")
    missing = [key for key in ("modules", "aim", "module_size") if key not in document]
    if missing:
        raise StructureFileError(f"{path}: missing {', '.join(missing)}")
    try:
        modules = modules_from_dicts(document["modules"] or [])
        structure = FlightStructure.from_aim(modules, np.asarray(document["aim"]), float(document["module_size"]))
    except (ModquadError, TypeError, ValueError) as error:
        raise StructureFileError(f"{path}: {error}") from None
    for key, default in (("lambda1", 1.0), ("lambda2", 1.0), ("lambda3", 0.0)):
        value = document.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise StructureFileError(f"{path}: {key} must be a finite number >= 0, got {value!r}")
    if "positions" in document:
        try:
            positions = np.asarray(document["positions"], dtype=np.float64)
        except (TypeError, ValueError):
            raise StructureFileError(f"{path}: positions must be an n x 3 list of numbers") from None
        if positions.shape != structure.positions.shape or not np.allclose(positions, structure.positions, atol=1e-6):
            raise StructureFileError(f"{path}: positions do not match the AIM")
    return structure, document

