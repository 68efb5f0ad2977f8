"""Closed-loop figures of issue 9 (ROS-free runner, no measurement noise, seed 0).

    source ros2_ws/env.sh && python benchmarks/bench_fault_flights.py

Structure: the case1 inventory (30 modules, 101 kg) as a 6 x 5 block (module m01 at a corner,
cells in inventory order), flying ``six_dof`` from trimmed on the reference at t = 0.

1. Saturation: max thrusts scaled to 60 % so the six_dof trajectory asks some modules for more
   than they have under min_norm: position / attitude RMS, commanded samples above a limit,
   for min_norm (+ the simulator's clipping) and thrust_limited (8 s).
2. Faults at t = 5 s (10 s flights): rim module m01 dead, weak at 50 %, stuck; RMS on [1, 5) s
   and [6, 10) s, peak position and attitude error in [5, 6) s.
3. Weight not carried: every module weak at 50 % (900 N of the 990 N weight) at t = 2 s,
   hover at 5 m: the statuses, the attitude error and the descent (vertical speed) after it.
4. Collinear after a fault: a four-module T (five_equal modules, cells (0,0), (1,0), (2,0),
   (1,1)) hovering at 5 m loses the stem module at t = 2 s: the status, finite commands, the
   attitude error and the height at the end.
5. Disturbances (integral_ratio 0 = PD and 0.5, integral_limit 0.5 m s): a constant 20 N wind
   along x from t = 0 and a 10 kg payload step at t = 2 s, hover at 1 m, 12 s: the residual
   position error (mean |e| over [10, 12) s) and the peak.

Each figure is from one deterministic run (no noise), so there is nothing to take a median of;
the run times are not figures here.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
import sys

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for extra in ("src/modquad_common", "src/modquad_opt", "src/modquad_sim", "src/modquad_ctrl"):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

from modquad_bringup.runner import NO_NOISE, run, RunConfig, RunResult  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_ctrl.controller import Gains  # noqa: E402
from modquad_ctrl.trajectories import Hover, SixDof  # noqa: E402
from modquad_sim.disturbances import Disturbances, Payload  # noqa: E402
from modquad_sim.faults import ModuleFault  # noqa: E402
from modquad_sim.metrics import quaternion_angle  # noqa: E402

T_CELLS = np.array([[0, 0], [1, 0], [2, 0], [1, 1]])


def case1_block(scale: float = 1.0) -> FlightStructure:
    modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * scale) for m in load_inventory("case1")
    )
    cells = np.array([[i % 6, i // 6] for i in range(len(modules))])
    return FlightStructure(modules, cells, 0.4)


def errors(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """(position error m, attitude error rad) per sample."""
    position = np.linalg.norm(result.states[:, 0:3] - result.reference_positions, axis=1)
    attitude = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    return position, attitude


def window_rms(values: np.ndarray, times: np.ndarray, start: float, stop: float) -> float:
    mask = (times >= start - 1e-9) & (times < stop - 1e-9)
    return float(np.sqrt(np.mean(values[mask] ** 2)))


def window_max(values: np.ndarray, times: np.ndarray, start: float, stop: float) -> float:
    mask = (times >= start - 1e-9) & (times < stop - 1e-9)
    return float(values[mask].max())


def saturation() -> None:
    print("1. saturation: case1 block, max thrusts x 0.6, six_dof, 8 s")
    structure = case1_block(0.6)
    for allocation in ("min_norm", "thrust_limited"):
        result = run(
            structure,
            SixDof(),
            RunConfig(duration=8.0, noise=NO_NOISE, allocation=allocation),
            np.random.default_rng(0),
        )
        t = result.tracking
        print(
            f"   {allocation:15s} position RMS {t.position_rms:.4f} m, attitude RMS "
            f"{math.degrees(t.attitude_rms):.3f} deg, "
            f"commanded samples above a limit {result.over_limit_samples} of {t.time.samples}"
        )


def faults() -> None:
    print(
        "2. faults at t = 5 s, case1 block, six_dof, 10 s (RMS [1, 5) s -> [6, 10) s; peak in [5, "
        "6) s)"
    )
    structure = case1_block()
    for label, fault in (
        ("no fault", None),
        ("m01 dead", ModuleFault("m01", 5.0, "dead")),
        ("m01 weak 50 %", ModuleFault("m01", 5.0, "weak", 0.5)),
        ("m01 stuck", ModuleFault("m01", 5.0, "stuck")),
    ):
        faults = () if fault is None else (fault,)
        result = run(
            structure,
            SixDof(),
            RunConfig(duration=10.0, noise=NO_NOISE, faults=faults),
            np.random.default_rng(0),
        )
        p, a = errors(result)
        t = result.times
        print(
            f"   {label:14s} position RMS {window_rms(p, t, 1, 5) * 1e3:.2f} -> "
            f"{window_rms(p, t, 6, 10) * 1e3:.2f} mm, "
            f"peak {window_max(p, t, 5, 6) * 1e3:.2f} mm; attitude RMS "
            f"{math.degrees(window_rms(a, t, 1, 5)):.3f} -> "
            f"{math.degrees(window_rms(a, t, 6, 10)):.3f} deg, peak "
            f"{math.degrees(window_max(a, t, 5, 6)):.3f} deg; "
            f"statuses {sorted(set(result.statuses))}, over-limit samples "
            f"{result.over_limit_samples}"
        )


def weight_not_carried() -> None:
    print("3. weight not carried: every module weak at 50 % at t = 2 s, hover at 5 m, 5 s")
    structure = case1_block()
    config = RunConfig(
        duration=5.0,
        noise=NO_NOISE,
        faults=tuple(ModuleFault(m.id, 2.0, "weak", 0.5) for m in structure.modules),
    )
    result = run(structure, Hover((0.0, 0.0, 5.0)), config, np.random.default_rng(0))
    _, a = errors(result)
    t = result.times
    after = t >= 2.5
    airborne = result.states[:, 2] > 0.01
    touchdown = t[~airborne & (t > 2.0)][0] if np.any(~airborne & (t > 2.0)) else float("nan")
    before = (t >= 2.0) & airborne
    print(
        "   statuses after 2 s "
        f"{sorted(set(s for s, k in zip(result.statuses, t, strict=True) if k >= 2.0))}; "
        "attitude error max "
        f"{math.degrees(a[after & airborne].max()):.3f} deg in the air after 2.5 s; vertical "
        "acceleration "
        f"{np.polyfit(t[before], result.states[before, 5], 1)[0]:.3f} m/s^2 from 2 s to touchdown "
        f"at {touchdown:.2f} s "
        f"(speed then {result.states[before, 5][-1]:.2f} m/s)"
    )


def collinear() -> None:
    print("4. T structure, stem module m4 dead at t = 2 s, hover at 5 m, 3 s")
    structure = FlightStructure(load_inventory("five_equal")[:4], T_CELLS, 0.4)
    config = RunConfig(
        duration=3.0, noise=NO_NOISE, faults=(ModuleFault(structure.modules[3].id, 2.0, "dead"),)
    )
    result = run(structure, Hover((0.0, 0.0, 5.0)), config, np.random.default_rng(0))
    _, a = errors(result)
    after = result.times >= 2.0
    print(
        "   statuses after 2 s "
        f"{sorted(set(s for s, k in zip(result.statuses, after, strict=True) if k))}; "
        "commands finite "
        f"{bool(np.all(np.isfinite(result.commands)))}; max commanded thrust after 2.01 s "
        f"{result.commands[result.times >= 2.01, :, 2].max():.3g} N; attitude error max "
        f"{math.degrees(a[after].max()):.3f} deg; "
        f"height at 3 s {result.states[-1, 2]:.3f} m"
    )


def disturbances() -> None:
    print("5. disturbances, case1 block, hover at 1 m, 12 s")
    structure = case1_block()
    gains = Gains(integral_ratio=0.5, integral_limit=0.5)
    for label, disturbance in (
        ("wind 20 N along x", Disturbances(wind_force=(20.0, 0.0, 0.0))),
        ("payload 10 kg at 2 s", Disturbances(payload=Payload(10.0, (0.1, 0.1, 0.2), 2.0))),
    ):
        for ratio in (0.0, 0.5):
            config = RunConfig(
                duration=12.0,
                noise=NO_NOISE,
                gains=dataclasses.replace(gains, integral_ratio=ratio),
                disturbances=disturbance,
            )
            result = run(structure, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
            p, _ = errors(result)
            t = result.times
            print(
                f"   {label:21s} integral_ratio {ratio}: mean |e| over [10, 12) s "
                f"{np.mean(p[t >= 10.0]) * 1e3:.3f} mm, "
                f"peak {p.max() * 1e3:.2f} mm"
            )


def main() -> int:
    saturation()
    faults()
    weight_not_carried()
    collinear()
    disturbances()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
