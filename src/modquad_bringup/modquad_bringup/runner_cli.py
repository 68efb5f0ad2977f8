"""``modquad-fly``: fly a structure in the ROS-free closed loop and print its tracking figures.

    modquad-fly STRUCTURE_FILE_OR_INVENTORY [--trajectory hover|circle|six_dof] [--duration S]
                [--seed N] [--height M] [--start reference|ground] [--no-noise]
                [--metrics-start S] [--plot FILE.png]
                [--allocation thrust_limited|min_norm] [--gain-mode scaled|fixed]
                [--nominal-mass KG] [--nominal-inertia JX JY JZ]
                [--feedforward-model true|nominal|none] [--integral-ratio R]
                [--fault ID:TIME:KIND[:FACTOR]]... [--max-thrust-scale S]

STRUCTURE_FILE_OR_INVENTORY is a structure file written by ``modquad-plan --output`` (JSON/YAML
with ``modules``, ``aim``, ``module_size``), or an inventory (shipped name or YAML path), which is
then planned in-process with the default optimizer and ``--seed``. Prints position / attitude RMS
errors, the thrust energy index, the saturation figures (modquad_sim.metrics), the commanded
samples above a module's limit and the allocation statuses seen. ``--fault`` (repeatable) makes a
module fail: ``m03:5.0:dead``, ``m07:2.5:weak:0.5``, ``m04:3:stuck`` (time s after the start;
the module ids of the structure file). ``--max-thrust-scale`` scales every module's max thrust
(e.g. 0.6 to make the limits bind). Exit status: 0,
1 when the input is rejected or the flight diverges (one-line reason), 2 on a usage error, 130 on
Ctrl-C.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import dataclasses
import math
import os
from pathlib import Path
import sys

import numpy as np

from modquad_common.cli_types import BoundedArgumentParser, finite_float, seed_int
from modquad_common.errors import ModquadError
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.allocators import ALLOCATION_METHODS, DEFAULT_ALLOCATION
from modquad_ctrl.controller import FEEDFORWARD_MODELS, GAIN_MODES, Gains
from modquad_ctrl.trajectories import make_trajectory, TRAJECTORY_NAMES
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.structure_file import load_structure_or_inventory
from modquad_sim.faults import parse_faults

from .runner import NO_NOISE, run, RunConfig, RunResult, START_MODES

PROG = "modquad-fly"


def build_parser() -> argparse.ArgumentParser:
    parser = BoundedArgumentParser(
        prog=PROG, description="Fly a modquad flight structure in the ROS-free closed loop."
    )
    parser.add_argument(
        "structure", help="structure file (modquad-plan --output) or inventory name / YAML path"
    )
    parser.add_argument(
        "--trajectory",
        choices=TRAJECTORY_NAMES,
        default="hover",
        help="reference (default: hover)",
    )
    parser.add_argument(
        "--duration", type=finite_float, default=10.0, help="s of sim time (default 10)"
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
        default="reference",
        help="trimmed on the reference, or on the ground",
    )
    parser.add_argument(
        "--no-noise", action="store_true", help="exact state feedback (no measurement noise)"
    )
    parser.add_argument(
        "--metrics-start", type=finite_float, default=0.0, help="s; earlier samples are not scored"
    )
    parser.add_argument(
        "--plot", type=Path, default=None, help="write a PNG of position and attitude tracking"
    )
    defaults = Gains()
    parser.add_argument(
        "--allocation",
        choices=ALLOCATION_METHODS,
        default=DEFAULT_ALLOCATION,
        help=f"default: {DEFAULT_ALLOCATION}",
    )
    parser.add_argument(
        "--gain-mode",
        choices=GAIN_MODES,
        default=defaults.gain_mode,
        help="scaled (per structure) or fixed",
    )
    parser.add_argument(
        "--nominal-mass",
        type=finite_float,
        default=defaults.nominal_mass,
        help="kg, of the fixed gains",
    )
    parser.add_argument(
        "--nominal-inertia",
        type=finite_float,
        nargs=3,
        default=list(defaults.nominal_inertia),
        metavar=("JX", "JY", "JZ"),
        help="kg m^2, principal moments of the fixed gains",
    )
    parser.add_argument(
        "--feedforward-model",
        choices=FEEDFORWARD_MODELS,
        default=defaults.feedforward_model,
        help="default: true",
    )
    parser.add_argument(
        "--integral-ratio",
        type=finite_float,
        default=defaults.integral_ratio,
        help="Ki = M wp^3 ratio (0 = PD)",
    )
    parser.add_argument(
        "--fault", action="append", default=[], help="ID:TIME:KIND[:FACTOR], repeatable"
    )
    parser.add_argument(
        "--max-thrust-scale",
        type=finite_float,
        default=1.0,
        help="scale of every max thrust (0, 1]",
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


def summary(result: RunResult, module_ids: Sequence[str] = ()) -> str:
    """Printable figures of a run."""
    t, e = result.tracking, result.thrust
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


def statuses(result: RunResult) -> str:
    """Samples per status: ``ok 1000`` or e.g.
    ``ok 500, weight_not_carried 501 (from 5.000 s)``.
    """
    parts = []
    times = result.times
    for status in dict.fromkeys(result.statuses):
        count = sum(1 for s in result.statuses if s == status)
        first = next(k for k, s in enumerate(result.statuses) if s == status)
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
        structure, label = load_structure(args.structure, args.seed)
        structure = scaled_max_thrusts(structure, args.max_thrust_scale)
        gains = Gains(
            integral_ratio=args.integral_ratio,
            gain_mode=args.gain_mode,
            nominal_mass=args.nominal_mass,
            nominal_inertia=tuple(args.nominal_inertia),
            feedforward_model=args.feedforward_model,
        )
        config = RunConfig(
            duration=args.duration,
            noise=NO_NOISE if args.no_noise else RunConfig().noise,
            gains=gains,
            start=args.start,
            metrics_start=args.metrics_start,
            allocation=args.allocation,
            faults=parse_faults(args.fault),
        )
        trajectory = make_trajectory(args.trajectory, args.height)
        print(
            f"{PROG}: {label}: {structure.n} modules, {structure.total_mass:.3f} kg; trajectory "
            f"{args.trajectory}"
        )
        result = run(structure, trajectory, config, np.random.default_rng(args.seed))
    except KeyboardInterrupt:
        return 130
    except ModquadError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    print(summary(result, [m.id for m in structure.modules]))
    if args.plot is not None:
        try:
            plot(result, args.plot, f"{args.trajectory}: {label}")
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
