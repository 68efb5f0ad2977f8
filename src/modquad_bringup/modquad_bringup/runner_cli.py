"""``modquad-fly``: fly a structure in the ROS-free closed loop and print its tracking figures.

    modquad-fly STRUCTURE_FILE_OR_INVENTORY [--trajectory hover|circle|six_dof]
                [--attitude-amplitude ROLL PITCH YAW] [--attitude-period ROLL PITCH YAW]
                [--regime a|b|c1|c2|d1|d2] [--duration S] [--seed N] [--height M]
                [--start reference|ground] [--no-noise] [--metrics-start S] [--plot FILE.png]
                [--json PATH] [--allocation thrust_limited|min_norm]
                [--allocation-priority weight_first|torque_first] [--no-governor]
                [--gain-mode scaled|fixed] [--nominal-mass KG] [--nominal-inertia JX JY JZ]
                [--feedforward-model true|nominal|none] [--integral-ratio R]
                [--integral-limit MS] [--fault ID:TIME:KIND[:FACTOR]]...
                [--max-thrust-scale S] [--wind-force FX FY FZ] [--payload-mass KG]
                [--payload-time S] [--land-at S]

STRUCTURE_FILE_OR_INVENTORY is a structure file written by ``modquad-plan --output`` (JSON/YAML
with ``modules``, ``aim``, ``module_size``), or an inventory (shipped name or YAML path), which is
then planned in-process with the default optimizer and ``--seed``. Prints position / attitude RMS
errors, the thrust energy index, the saturation figures (modquad_sim.metrics), the commanded
samples above a module's limit, the allocation statuses and flight phases seen, the lift-off
time, the reference governor's smallest factor and the touchdown speed. ``--fault``
(repeatable) makes a module fail: ``m03:5.0:dead``, ``m07:2.5:weak:0.5``, ``m04:3:stuck`` (time s
after the start; the module ids of the structure file). ``--max-thrust-scale`` scales every
module's max thrust (e.g. 0.6 to make the limits bind). ``--attitude-amplitude`` (deg) and
``--attitude-period`` (s) set the roll, pitch and yaw sinusoids of ``six_dof`` (defaults 5/5/10
deg at 4/5/6 s). ``--regime`` flies a regime of the study (``docs/results.md``: its reference,
gains, allocation and max-thrust factor, from the ground; duration 30 s and metrics from 5 s
unless given). ``--wind-force`` (N, world) is a constant wind from the start, ``--payload-mass``
a payload step at ``--payload-time``; ``--land-at`` requests a landing then (the node's ``land``
service). ``--json PATH`` writes the flight's metrics (module docstring of :func:`metrics`).
Exit status: 0, 1 when the input is rejected or the flight diverges (one-line reason), 2 on a
usage error, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import dataclasses
import json
import math
import os
from pathlib import Path
import sys
from typing import Any

import numpy as np

from modquad_common.cli_types import BoundedArgumentParser, finite_float, seed_int
from modquad_common.errors import ModquadError
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.allocators import ALLOCATION_METHODS, DEFAULT_ALLOCATION
from modquad_ctrl.controller import FEEDFORWARD_MODELS, GAIN_MODES, Gains
from modquad_ctrl.priority import DEFAULT_PRIORITY, Priority, PRIORITY_ORDERS
from modquad_ctrl.trajectories import make_trajectory, Trajectory, TRAJECTORY_NAMES
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.structure_file import load_structure_or_inventory
from modquad_sim.disturbances import Disturbances, Payload
from modquad_sim.faults import parse_faults

from .runner import GROUND_CONTACT, NO_NOISE, run, RunConfig, RunResult, START_MODES

PROG = "modquad-fly"
#: What ``--regime`` sets, and the defaults it changes (the study's flights).
REGIME_OPTIONS = (
    "trajectory",
    "attitude_amplitude",
    "attitude_period",
    "allocation",
    "gain_mode",
    "nominal_mass",
    "nominal_inertia",
    "feedforward_model",
    "max_thrust_scale",
    "start",
)


def build_parser() -> argparse.ArgumentParser:
    """The options of the module docstring; the ones ``--regime`` sets default to None."""
    parser = BoundedArgumentParser(
        prog=PROG, description="Fly a modquad flight structure in the ROS-free closed loop."
    )
    parser.add_argument(
        "structure", help="structure file (modquad-plan --output) or inventory name / YAML path"
    )
    parser.add_argument(
        "--trajectory", choices=TRAJECTORY_NAMES, default=None, help="reference (default: hover)"
    )
    parser.add_argument(
        "--attitude-amplitude",
        type=finite_float,
        nargs=3,
        default=None,
        metavar=("ROLL", "PITCH", "YAW"),
        help="deg, six_dof attitude sinusoid amplitudes (default 5 5 10)",
    )
    parser.add_argument(
        "--attitude-period",
        type=finite_float,
        nargs=3,
        default=None,
        metavar=("ROLL", "PITCH", "YAW"),
        help="s, six_dof attitude sinusoid periods (default 4 5 6)",
    )
    parser.add_argument(
        "--regime",
        choices=("a", "b", "c1", "c2", "d1", "d2"),
        default=None,
        help="fly a regime of the study (docs/results.md) from the ground",
    )
    parser.add_argument(
        "--duration", type=finite_float, default=None, help="s of sim time (default 10; regime 30)"
    )
    parser.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        help="seed of the noise (and of the planner for an inventory)",
    )
    parser.add_argument(
        "--height", type=finite_float, default=1.0, help="m, height of the reference (default 1)"
    )
    parser.add_argument(
        "--start",
        choices=START_MODES,
        default=None,
        help="trimmed on the reference (default), or on the ground",
    )
    parser.add_argument(
        "--no-noise", action="store_true", help="exact state feedback (no measurement noise)"
    )
    parser.add_argument(
        "--metrics-start",
        type=finite_float,
        default=None,
        help="s; earlier samples are not scored (default 0; regime 5)",
    )
    parser.add_argument(
        "--plot", type=Path, default=None, help="write a PNG of position and attitude tracking"
    )
    parser.add_argument(
        "--json", type=Path, default=None, help="write the flight's metrics as JSON to PATH"
    )
    defaults = Gains()
    parser.add_argument(
        "--allocation",
        choices=ALLOCATION_METHODS,
        default=None,
        help=f"default: {DEFAULT_ALLOCATION}",
    )
    parser.add_argument(
        "--allocation-priority",
        choices=tuple(PRIORITY_ORDERS),
        default=DEFAULT_PRIORITY.order,
        help=f"what thrust_limited keeps first out of reach (default {DEFAULT_PRIORITY.order})",
    )
    parser.add_argument(
        "--no-governor", action="store_true", help="fly the reference unscaled (no governor)"
    )
    parser.add_argument(
        "--gain-mode", choices=GAIN_MODES, default=None, help="scaled (per structure) or fixed"
    )
    parser.add_argument(
        "--nominal-mass", type=finite_float, default=None, help="kg, of the fixed gains"
    )
    parser.add_argument(
        "--nominal-inertia",
        type=finite_float,
        nargs=3,
        default=None,
        metavar=("JX", "JY", "JZ"),
        help="kg m^2, principal moments of the fixed gains",
    )
    parser.add_argument(
        "--feedforward-model", choices=FEEDFORWARD_MODELS, default=None, help="default: true"
    )
    parser.add_argument(
        "--integral-ratio",
        type=finite_float,
        default=defaults.integral_ratio,
        help=f"Ki = M wp^3 ratio (0 = PD; default {defaults.integral_ratio:.4g})",
    )
    parser.add_argument(
        "--integral-limit",
        type=finite_float,
        default=defaults.integral_limit,
        help=f"m s, bound of the position-error integral (default {defaults.integral_limit:g})",
    )
    parser.add_argument(
        "--fault", action="append", default=[], help="ID:TIME:KIND[:FACTOR], repeatable"
    )
    parser.add_argument(
        "--max-thrust-scale",
        type=finite_float,
        default=None,
        help="scale of every max thrust (0, 1]",
    )
    parser.add_argument(
        "--wind-force",
        type=finite_float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("FX", "FY", "FZ"),
        help="N, world: a constant wind force from the start",
    )
    parser.add_argument(
        "--payload-mass",
        type=finite_float,
        default=0.0,
        help="kg: a payload fixed at the mass centre at --payload-time (0 = none)",
    )
    parser.add_argument(
        "--payload-time", type=finite_float, default=0.0, help="s after the start (default 0)"
    )
    parser.add_argument(
        "--land-at", type=finite_float, default=None, help="s: request a landing at this time"
    )
    return parser


def scaled_max_thrusts(structure: FlightStructure, scale: float) -> FlightStructure:
    """The structure with every module's max thrust times ``scale`` (in (0, 1])."""
    if not (0.0 < scale <= 1.0):
        raise ModquadError(f"--max-thrust-scale must be in (0, 1], got {scale}")
    if scale == 1.0:
        return structure
    modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * scale) for m in structure.modules
    )
    return FlightStructure(modules, structure.cells, structure.module_size)


def load_structure(name: str, seed: int) -> tuple[FlightStructure, str]:
    """The structure of a structure file, or the planned structure of an inventory.

    Returned with a label.
    """
    path = Path(name)
    if path.suffix.lower() in (".json", ".yaml", ".yml") and os.path.lexists(path):
        # read and parsed once, within the bounded reader's limits, whatever the file is
        loaded = load_structure_or_inventory(path)
        if isinstance(loaded, FlightStructure):
            return loaded, f"structure file {path}"
        modules = loaded
    else:
        modules = load_inventory(name)
    result = plan(modules, PlannerSettings(seed=seed))
    return (
        result.structure,
        f"inventory {name} planned (default optimizer, seed {seed}, fitness {result.fitness:.4g})",
    )


@dataclasses.dataclass(frozen=True)
class FlightSettings:
    """What the options resolve to: the run, the reference, the max-thrust scale, a label."""

    config: RunConfig
    trajectory: Trajectory
    trajectory_name: str
    max_thrust_scale: float


def flight_settings(args: argparse.Namespace) -> FlightSettings:
    """The run of the options (``--regime`` first, then the explicit options; raises
    ModquadError on a bad combination).
    """
    values: dict[str, Any] = {}
    if args.regime is not None:
        given = [
            "--" + name.replace("_", "-")
            for name in REGIME_OPTIONS
            if getattr(args, name) is not None
        ]
        if given:
            raise ModquadError(f"--regime {args.regime} sets {', '.join(given)} itself")
        values = _regime_values(args.regime)
    trajectory_name = values.get("trajectory_name", args.trajectory or "hover")
    trajectory = values.get("trajectory") or make_trajectory(
        trajectory_name,
        args.height,
        _radians(args.attitude_amplitude),
        None if args.attitude_period is None else tuple(args.attitude_period),
    )
    gain_options = dict(values.get("gain_options", {}))
    for name in ("gain_mode", "nominal_mass", "feedforward_model"):
        if getattr(args, name) is not None:
            gain_options[name] = getattr(args, name)
    if args.nominal_inertia is not None:
        gain_options["nominal_inertia"] = tuple(args.nominal_inertia)
    gains = Gains(
        integral_ratio=args.integral_ratio, integral_limit=args.integral_limit, **gain_options
    )
    payload = None
    if args.payload_mass != 0.0:
        payload = Payload(args.payload_mass, (0.0, 0.0, 0.0), args.payload_time)
    duration = args.duration if args.duration is not None else values.get("duration", 10.0)
    metrics_start = (
        args.metrics_start if args.metrics_start is not None else values.get("metrics_start", 0.0)
    )
    config = RunConfig(
        duration=duration,
        noise=NO_NOISE if args.no_noise else RunConfig().noise,
        gains=gains,
        start=args.start or values.get("start", "reference"),
        metrics_start=metrics_start,
        allocation=args.allocation or values.get("allocation", DEFAULT_ALLOCATION),
        faults=parse_faults(args.fault),
        disturbances=Disturbances(wind_force=tuple(args.wind_force), payload=payload),
        priority=Priority(args.allocation_priority, DEFAULT_PRIORITY.margin),
        governor=not args.no_governor,
        land_at=args.land_at,
    )
    scale = (
        args.max_thrust_scale
        if args.max_thrust_scale is not None
        else values.get("max_thrust_scale", 1.0)
    )
    return FlightSettings(config, trajectory, trajectory_name, scale)


def _radians(degrees: Sequence[float] | None) -> tuple[float, float, float] | None:
    if degrees is None:
        return None
    roll, pitch, yaw = (math.radians(v) for v in degrees)
    return roll, pitch, yaw


def _regime_values(key: str) -> dict[str, Any]:
    """The study's settings of regime ``key`` (modquad_bringup.evaluation.study)."""
    from .evaluation import study

    regime = {r.key: r for r in study.available_regimes()[0]}[key]
    run_options = dict(regime.run_options)
    return {
        "trajectory": regime.trajectory,
        "trajectory_name": f"regime {key} (six_dof)",
        "gain_options": dict(regime.gain_options),
        "allocation": run_options.get("allocation", DEFAULT_ALLOCATION),
        "max_thrust_scale": regime.max_thrust_factor,
        "start": "ground",
        "duration": 30.0,
        "metrics_start": study.TAKEOFF,
    }


def metrics(result: RunResult) -> dict[str, Any]:
    """The flight's metrics (``--json``), keys in the order of issue 15.

    * ``lift_off_time_s``: first time the true z is above its start + 0.05 m (null: never, or
      the flight started in the air);
    * ``position_rms_m``, ``attitude_rms_rad``: from ``--metrics-start`` on, against the
      requested reference (the trajectory, not the governed one);
    * ``max_attitude_error_rad``: the largest geodesic attitude error, same window;
    * ``over_limit_samples``: commands above a module's available max thrust + 1e-6 N (whole
      flight);
    * ``statuses``, ``phases``: allocation status / flight phase -> samples (whole flight);
    * ``governor_min_scale``: the smallest factor of the reference governor (1: never limited);
    * ``touchdown_speed_mps``: downward speed at the first ground contact after lift-off (null:
      none).
    """
    tracking = result.tracking
    return {
        "lift_off_time_s": result.lift_off_time,
        "position_rms_m": float(tracking.position_rms),
        "attitude_rms_rad": float(tracking.attitude_rms),
        "max_attitude_error_rad": float(tracking.attitude_max),
        "over_limit_samples": int(np.count_nonzero(result.over_limit)),
        "statuses": _counts(result.statuses),
        "phases": _counts(result.phases),
        "governor_min_scale": float(np.min(result.governor_scales)),
        "touchdown_speed_mps": result.touchdown_speed,
    }


def _counts(values: Sequence[str]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for value in values:
        counts[value] = counts.get(value, 0) + 1
    return counts


def summary(result: RunResult, module_ids: Sequence[str] = ()) -> str:
    """Printable figures of a run."""
    t, e = result.tracking, result.thrust
    lift = result.lift_off_time
    lifted = "never" if lift is None else f"{lift:.2f} s"
    if result.states[0, 2] > GROUND_CONTACT:
        lifted = "- (started in the air)"
    touchdown = result.touchdown_speed
    return "\n".join(
        [
            f"samples          {t.time.samples} at {t.time.sample_rate:.4g} Hz "
            f"over {t.time.duration:.3f} s",
            f"position RMS     {t.position_rms:.4g} m (max {t.position_max:.4g} m)",
            f"attitude RMS     {t.attitude_rms:.4g} rad = {math.degrees(t.attitude_rms):.4g} deg "
            f"(max {math.degrees(t.attitude_max):.4g} deg)",
            f"thrust energy    {e.energy_index:.6g} N^2 "
            f"(sum over samples of |T|^2; mean {e.mean_squared_thrust:.4g} N^2)",
            f"max thrust       {e.max_fraction:.3f} of max_thrust; "
            f"saturated samples {e.saturated_samples}",
            f"over limit       {result.over_limit_samples} samples with a commanded thrust above "
            "the module's limit",
            f"allocation       {statuses(result)}",
            f"phases           {statuses(result, result.phases)}",
            f"lift-off         {lifted}; governor min "
            f"scale {float(np.min(result.governor_scales)):.3f}; touchdown "
            f"{'none' if touchdown is None else f'{touchdown:.3f} m/s'}",
            f"faults           {faults_seen(result, module_ids)}",
        ]
    )


def faults_seen(result: RunResult, module_ids: Sequence[str]) -> str:
    """``none`` or e.g. ``m2 dead from 5.000 s``: each module's health changes as the
    controller saw them.
    """
    names = {1: "weak", 2: "stuck", 3: "dead"}
    parts = []
    for i, module_id in enumerate(module_ids):
        previous = 0
        for k, code in enumerate(result.health[:, i].tolist()):
            if code != previous:
                parts.append(
                    f"{module_id} {names.get(code, 'healthy')} from {result.times[k]:.3f} s"
                )
                previous = code
    return ", ".join(parts) if parts else "none"


def statuses(result: RunResult, values: Sequence[str] | None = None) -> str:
    """Samples per status (or per value of ``values`` (N,), e.g. the phases): ``ok 1000`` or
    e.g. ``ok 500, weight_not_carried 501 (from 5.000 s)``.
    """
    parts = []
    times = result.times
    values = result.statuses if values is None else values
    for status in dict.fromkeys(values):
        count = sum(1 for s in values if s == status)
        first = next(k for k, s in enumerate(values) if s == status)
        parts.append(f"{status} {count}" + (f" (from {times[first]:.3f} s)" if first else ""))
    return ", ".join(parts)


def plot(result: RunResult, path: Path, title: str) -> None:
    """Position (reference dashed) and attitude error over time, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from modquad_sim.metrics import quaternion_angle

    t = result.times
    fig, (ax_p, ax_a) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, axis in enumerate("xyz"):
        (line,) = ax_p.plot(t, result.states[:, i], label=axis)
        ax_p.plot(t, result.reference_positions[:, i], "--", color=line.get_color())
    ax_p.set_ylabel("position, m (dashed: reference)")
    ax_p.legend(loc="upper right")
    ax_a.plot(
        t, np.degrees(quaternion_angle(result.states[:, 6:10], result.reference_quaternions))
    )
    ax_a.set_ylabel("attitude error, deg")
    ax_a.set_xlabel("time, s")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = flight_settings(args)
        structure, label = load_structure(args.structure, args.seed)
        structure = scaled_max_thrusts(structure, settings.max_thrust_scale)
        print(
            f"{PROG}: {label}: {structure.n} modules, {structure.total_mass:.3f} kg; trajectory "
            f"{settings.trajectory_name}"
        )
        result = run(
            structure, settings.trajectory, settings.config, np.random.default_rng(args.seed)
        )
    except KeyboardInterrupt:
        return 130
    except ModquadError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    print(summary(result, [m.id for m in structure.modules]))
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(metrics(result), indent=2) + "\n")
        except OSError as error:
            print(f"{PROG}: cannot write {args.json}: {error.strerror or error}", file=sys.stderr)
            return 1
        print(f"json             {args.json}")
    if args.plot is not None:
        try:
            plot(result, args.plot, f"{settings.trajectory_name}: {label}")
        except ImportError:
            print(f"{PROG}: error: --plot needs matplotlib", file=sys.stderr)
            return 1
        except OSError as error:
            reason = error.strerror or error
            print(f"{PROG}: error: cannot write {args.plot}: {reason}", file=sys.stderr)
            return 1
        print(f"plot             {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
