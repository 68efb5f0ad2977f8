"""The study's raw data: every flight's figures and every flown structure as CSV, each with a
JSON Schema (draft 2020-12) beside it, and the reader the document's statistics use.

``flights.csv``: one row per flight (regime x structure x noise seed); ``structures.csv``: one
row per flown structure (the study's inputs: where it came from, its fitness terms, its layout
and module order). The report computes its summary, intervals and replication tables from the
rows read back by :func:`read_flights` (so what is printed can be re-derived from the files).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import csv
from dataclasses import dataclass
import json
from pathlib import Path
from typing import Any

from modquad_opt.model.fitness import structure_fitness

from .flight_metrics import FlightFigures
from .study import RegimeResult, SampledStructure

FLIGHTS_CSV = "flights.csv"
STRUCTURES_CSV = "structures.csv"


@dataclass(frozen=True)
class Column:
    """One CSV column: name, JSON type ("string" | "integer" | "number" | "boolean"), unit,
    description, and how a flight (or structure) gives its value.
    """

    name: str
    kind: str
    unit: str
    description: str


#: (column, value of a FlightFigures) of the flight metrics.
FLIGHT_METRICS: tuple[tuple[Column, Callable[[FlightFigures], Any]], ...] = (
    (
        Column("energy_sum", "number", "N^2", "sum_k sum_i T_i,k^2 after the take-off window"),
        lambda f: f.energy.total_sum,
    ),
    (
        Column("energy_integral", "number", "N^2 s", "the same times the sample period"),
        lambda f: f.energy.total_integral,
    ),
    (
        Column("hover_integral", "number", "N^2 s", "minimum-norm hover part, integrated"),
        lambda f: f.energy.hover_integral,
    ),
    (
        Column("rest_integral", "number", "N^2 s", "energy_integral - hover_integral"),
        lambda f: f.energy.rest_integral,
    ),
    (
        Column("position_rms_all", "number", "m", "position RMS over the whole flight"),
        lambda f: f.position_rms_all,
    ),
    (
        Column("position_rms", "number", "m", "position RMS after the take-off window"),
        lambda f: f.position_rms,
    ),
    (
        Column("attitude_rms", "number", "rad", "geodesic attitude RMS after the take-off window"),
        lambda f: f.attitude_rms,
    ),
    (
        Column("saturated_samples", "integer", "", "samples with a module at its max thrust"),
        lambda f: f.saturated_samples,
    ),
    (
        Column("lift_off_time", "number", "s", "first time 0.05 m above the start (empty: never)"),
        lambda f: f.lift_off_time,
    ),
    (
        Column("over_limit_samples", "integer", "", "samples commanding above a max thrust"),
        lambda f: f.over_limit_samples,
    ),
    (
        Column("governor_min_scale", "number", "", "smallest reference-governor factor"),
        lambda f: f.governor_min_scale,
    ),
    (
        Column(
            "outcome",
            "string",
            "",
            "ok | never lifted | touched down | diverged (modquad_bringup.evaluation."
            "flight_outcome)",
        ),
        lambda f: f.outcome,
    ),
)

FLIGHT_KEYS = (
    Column("regime", "string", "", "regime key (docs/results.md, Design of the flight study)"),
    Column("structure", "string", "", "structure label (structures.csv)"),
    Column("noise_seed", "integer", "", "numpy default_rng seed of the measurement noise"),
    Column("duration", "number", "s", "flight duration"),
    Column("takeoff", "number", "s", "end of the take-off window"),
)

STRUCTURE_COLUMNS = (
    Column("structure", "string", "", "label"),
    Column("source", "string", "", "where it came from (GA1 / default seed, random layout)"),
    Column("ga_seed", "integer", "", "GA1 / default optimizer seed (empty: random layout)"),
    Column("generation", "integer", "", "GA1 generation (empty: not from GA1)"),
    Column("sampled", "boolean", "", "a Table I sample (false: planned with lambda3 > 0)"),
    Column("in_paper_span", "boolean", "", "GA1 G(10)..last or the default of that seed"),
    Column("fitness", "number", "", "the paper's fitness (lambda1 = lambda2 = 1, lambda3 = 0)"),
    Column("condition", "number", "", "cond(D_bar)"),
    Column("hover_energy", "number", "N^2", "minimum-norm level hover sum_i T_i^2"),
    Column("hover_margin", "number", "N", "min over modules of max thrust - hover thrust"),
    Column("module_ids", "string", "", "JSON list: module ids in cell order"),
    Column("cells", "string", "", "JSON list of [x, y] grid cells (module size 0.4 m)"),
)


def _schema(title: str, columns: Sequence[Column]) -> dict[str, Any]:
    properties = {}
    for c in columns:
        kind: Any = c.kind
        if c.name in ("lift_off_time", "ga_seed", "generation"):
            kind = [c.kind, "null"]
        entry: dict[str, Any] = {"type": kind, "description": c.description}
        if c.unit:
            entry["unit"] = c.unit
        properties[c.name] = entry
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": "One CSV row (header = the property names, in this order; an empty "
        "cell is null; booleans are true/false).",
        "type": "object",
        "properties": properties,
        "required": [c.name for c in columns],
        "additionalProperties": False,
    }


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def _parse(value: str, kind: str) -> Any:
    if value == "":
        return None
    if kind == "integer":
        return int(value)
    if kind == "number":
        return float(value)
    if kind == "boolean":
        return value == "true"
    return value


def write_raw_data(
    directory: Path,
    flown: Sequence[SampledStructure],
    sampled_count: int,
    regimes: Sequence[RegimeResult],
    duration: float,
    takeoff: float,
) -> tuple[Path, Path]:
    """Write flights.csv, structures.csv and their ``*.schema.json`` into ``directory``;
    ``flown[:sampled_count]`` are the Table I samples. Returns the two CSV paths.
    """
    directory.mkdir(parents=True, exist_ok=True)
    flight_columns = FLIGHT_KEYS + tuple(c for c, _ in FLIGHT_METRICS)
    flights = directory / FLIGHTS_CSV
    with flights.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([c.name for c in flight_columns])
        for result in regimes:
            for s, structure in enumerate(flown):
                for k, seed in enumerate(result.seeds):
                    figures = result.figures[s][k]
                    writer.writerow(
                        [result.regime.key, structure.label, seed, duration, takeoff]
                        + [_cell(getter(figures)) for _, getter in FLIGHT_METRICS]
                    )
    structures = directory / STRUCTURES_CSV
    with structures.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([c.name for c in STRUCTURE_COLUMNS])
        for index, sampled in enumerate(flown):
            terms = structure_fitness(sampled.structure)
            writer.writerow(
                [
                    sampled.label,
                    sampled.source,
                    _cell(sampled.ga_seed),
                    _cell(sampled.generation),
                    _cell(index < sampled_count),
                    _cell(sampled.in_paper_span and index < sampled_count),
                    _cell(float(sampled.fitness)),
                    _cell(float(terms.condition)),
                    _cell(float(terms.hover_thrusts @ terms.hover_thrusts)),
                    _cell(float(terms.hover_margin)),
                    json.dumps([m.id for m in sampled.structure.modules]),
                    json.dumps(sampled.structure.cells.tolist()),
                ]
            )
    for path, title, columns in (
        (flights, "modquad study: one flight", flight_columns),
        (structures, "modquad study: one flown structure", STRUCTURE_COLUMNS),
    ):
        path.with_suffix(".schema.json").write_text(
            json.dumps(_schema(title, columns), indent=2) + "\n"
        )
    return flights, structures


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of a CSV written by :func:`write_raw_data`, typed by the schema beside it."""
    schema = json.loads(path.with_suffix(".schema.json").read_text())
    kinds = {}
    for name, entry in schema["properties"].items():
        kind = entry["type"]
        kinds[name] = kind[0] if isinstance(kind, list) else kind
    with path.open(newline="") as stream:
        reader = csv.DictReader(stream)
        if reader.fieldnames != schema["required"]:
            raise ValueError(f"{path}: columns {reader.fieldnames} are not the schema's")
        return [{k: _parse(v, kinds[k]) for k, v in row.items()} for row in reader]


def read_flights(directory: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(flight rows, structure rows) of the raw data in ``directory``."""
    return read_rows(directory / FLIGHTS_CSV), read_rows(directory / STRUCTURES_CSV)


STUDY_INPUTS_JSON = "study_inputs.json"


def write_study_inputs(
    directory: Path, plan: Any, regimes: Sequence[RegimeResult], takeoff: float
) -> Path:
    """``study_inputs.json``: the run's plan (seeds, sizes, durations) and every flown regime's
    definition (reference, gain and run options, max-thrust factor) -- with structures.csv,
    what a re-analysis needs to fly the study again.
    """
    from dataclasses import asdict, fields

    def plain(value: Any) -> Any:
        if isinstance(value, dict):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value

    regime_rows = []
    for result in regimes:
        r = result.regime
        trajectory = {
            f.name: plain(getattr(r.trajectory, f.name))
            for f in fields(r.trajectory)
            if not f.name.startswith("_")
        }
        regime_rows.append(
            {
                "key": r.key,
                "title": r.title,
                "trajectory": {"type": type(r.trajectory).__name__, **trajectory},
                "gain_options": {k: plain(v) for k, v in r.gain_options},
                "run_options": {k: plain(v) for k, v in r.run_options},
                "max_thrust_factor": r.max_thrust_factor,
                "noise_seeds": list(result.seeds),
            }
        )
    path = directory / STUDY_INPUTS_JSON
    path.write_text(
        json.dumps(
            {"plan": plain(asdict(plan)), "takeoff_window": takeoff, "regimes": regime_rows},
            indent=2,
        )
        + "\n"
    )
    return path
