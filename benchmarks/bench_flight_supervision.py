"""Closed-loop figures of issue 15 (ROS-free runner: the controller node's core, flight phases,
reference governor, default integral action).

    source ros2_ws/env.sh && nice -n 10 python benchmarks/bench_flight_supervision.py
        [--priority weight_first|torque_first] [--sections faults landing safe residuals]
        [--jobs 2]

Flights and metrics, fixed before the first run:

* **faults** -- case1 (the default optimizer's layout, seed 1, 30 modules, 101 kg) from the
  ground on the study's aggressive reference (roll/pitch/yaw 20/20/40 deg at 2/2.5/3 s,
  regime b), noise seed 0, 14 s, max thrusts x 1 and x 0.7 (regime d2): module m01 dead, weak
  at 50 % or stuck, at take-off (0.3 s, on the ground / lifting off) or mid-manoeuvre (8 s).
  Per flight: lift-off time, commands above the available max thrust (whole flight), the
  statuses seen, the largest attitude error and the position RMS from 1 s after the fault to
  the end (take-off faults: from 5 s) against the same flight without a fault, and the
  *recovery*: the first time after the fault from which the position error stays within
  10 mm of the fault-free flight's (None: never), and the largest difference of the two errors
  after the fault.
* **landing** -- case1 hovering at 1 m and 3 m from the ground, ``land_at`` 5 s after its climb
  (3 s per metre), noise on:
  the largest descent speed while landing and the touchdown speed (limits 0.5 and 0.3 m/s).
* **safe** -- the safe actions split by physics (no noise): the five_equal plus losing both
  y arms at 1 s hovering at 2 m (collinear, mass centre on the line: level descent); the T of
  four five_equal modules losing its stem at 1 s from 0.5 m and from 2 m (mass centre off the
  line: thrust cut); case1 as a 6 x 5 block with every module weak at 50 % at 1 s hovering at
  5 m (weight not carried). Per flight: the safe action, the largest attitude error while
  airborne, the touchdown speed.
* **residuals** -- case1 hovering at 1 m for 30 s from the ground with the shipped integral
  action, noise seeds 0-4: no disturbance, a 20 N wind along x from the start, a 10 kg payload
  at 5 s. Per flight over [25, 30) s: |mean e| (the residual, mm) and mean |e| (mm, with the
  noise-driven jitter).

``--priority`` sets the allocation's priority order of a demand out of reach (the order
measurement of issue 15). Prints wall, CPU (this process and its workers) and 1-min load.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import dataclasses
import math
import os
import resource
import sys
import time

import numpy as np

from modquad_bringup.evaluation.study import AGGRESSIVE, with_max_thrust_factor
from modquad_bringup.runner import NO_NOISE, run, RunConfig, RunResult
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.priority import DEFAULT_PRIORITY, Priority, PRIORITY_ORDERS
from modquad_ctrl.trajectories import Hover
from modquad_opt.planner import plan, PlannerSettings
from modquad_sim.disturbances import Disturbances, Payload
from modquad_sim.faults import ModuleFault
from modquad_sim.metrics import quaternion_angle

SECTIONS = ("faults", "landing", "safe", "residuals")
FAULT_TIMES = {"take-off": 0.3, "mid-manoeuvre": 8.0}
RECOVERY_BAND = 0.01  # m
PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
T_CELLS = np.array([[0, 0], [1, 0], [2, 0], [1, 1]])


def _case1() -> FlightStructure:
    return plan(load_inventory("case1"), PlannerSettings(seed=1)).structure


def _block(scale: float = 1.0) -> FlightStructure:
    modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * scale) for m in load_inventory("case1")
    )
    return FlightStructure(modules, np.array([[i % 6, i // 6] for i in range(30)]), 0.4)


def _errors(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    position = np.linalg.norm(result.states[:, 0:3] - result.reference_positions, axis=1)
    attitude = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    return position, attitude


def _fault_flight(task):
    structure, fault, priority = task
    config = RunConfig(
        duration=14.0, start="ground", faults=() if fault is None else (fault,), priority=priority
    )
    return run(structure, AGGRESSIVE, config, np.random.default_rng(0))


def faults(priority: Priority, jobs: int) -> None:
    print("faults on the aggressive reference from the ground, case1 default layout, 14 s")
    case1 = _case1()
    for factor in (1.0, 0.7):
        structure = with_max_thrust_factor(case1, factor)
        cases = [("none", None)] + [
            (f"{kind} at {when}", ModuleFault("m01", at, kind, 0.5 if kind == "weak" else 0.0))
            for when, at in FAULT_TIMES.items()
            for kind in ("dead", "weak", "stuck")
        ]
        tasks = [(structure, fault, priority) for _, fault in cases]
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_fault_flight, tasks))
        p0, _ = _errors(results[0])
        print(f"  max thrusts x {factor:g}")
        for (label, fault), result in zip(cases, results, strict=True):
            p, a = _errors(result)
            t = result.times
            start = 5.0 if fault is None or fault.time < 5.0 else fault.time + 1.0
            window = t >= start - 1e-9
            statuses = sorted(set(result.statuses))
            recovery, peak = "-", ""
            if fault is not None:
                after = t >= fault.time - 1e-9
                peak = (
                    f"; peak off the fault-free flight {np.abs(p - p0)[after].max() * 1e3:.1f} mm"
                )
                off = np.flatnonzero(after & (np.abs(p - p0) > RECOVERY_BAND))
                recovery = (
                    "0.00 s"
                    if off.size == 0
                    else (
                        f"{t[off[-1] + 1] - fault.time:.2f} s" if off[-1] + 1 < t.size else "never"
                    )
                )
            lift = result.lift_off_time
            print(
                f"    {label:24s} lift-off {'never' if lift is None else f'{lift:.2f} s'}; "
                f"over-limit {int(np.count_nonzero(result.over_limit))}; "
                f"pos RMS {np.sqrt(np.mean(p[window] ** 2)) * 1e3:.1f} mm "
                f"(no fault {np.sqrt(np.mean(p0[window] ** 2)) * 1e3:.1f}); "
                f"max att {math.degrees(a[window].max()):.2f} deg; recovery {recovery}{peak}; "
                f"governor min {result.governor_scales.min():.3f}; statuses {statuses}"
            )


def landing(priority: Priority) -> None:
    print(
        "landing: case1 default layout from the ground, land 5 s after the climb (3 s per m), "
        "noise seed 0"
    )
    case1 = _case1()
    for height in (1.0, 3.0):
        result = run(
            case1,
            Hover((0.0, 0.0, height)),
            RunConfig(duration=3 * height + 5 + height / 0.2 + 8, start="ground",
                      land_at=3 * height + 5, priority=priority),
            np.random.default_rng(0),
        )  # fmt: skip
        phases = np.array(result.phases)
        descent = -result.states[phases == "landing", 5].min()
        print(
            f"  from {height:g} m: largest descent speed {descent:.3f} m/s, touchdown "
            f"{result.touchdown_speed:.3f} m/s, phases "
            f"{list(dict.fromkeys(result.phases))}"
        )


def safe(priority: Priority) -> None:
    print("safe actions split by physics (no noise)")
    five = load_inventory("five_equal")
    flights = [
        (
            "plus, both y arms dead at 1 s, 2 m (c = 0)",
            FlightStructure(five, PLUS, 0.4),
            (ModuleFault("m3", 1.0, "dead"), ModuleFault("m5", 1.0, "dead")),
            2.0,
            16.0,
        ),
        (
            "T, stem dead at 1 s, 0.5 m (c != 0)",
            FlightStructure(five[:4], T_CELLS, 0.4),
            (ModuleFault(five[3].id, 1.0, "dead"),),
            0.5,
            3.0,
        ),
        (
            "T, stem dead at 1 s, 2 m (c != 0)",
            FlightStructure(five[:4], T_CELLS, 0.4),
            (ModuleFault(five[3].id, 1.0, "dead"),),
            2.0,
            3.0,
        ),
        (
            "case1 block, all weak 50 % at 1 s, 5 m",
            _block(),
            tuple(ModuleFault(m.id, 1.0, "weak", 0.5) for m in load_inventory("case1")),
            5.0,
            6.0,
        ),
    ]
    for label, structure, fault_set, height, duration in flights:
        result = run(
            structure,
            Hover((0.0, 0.0, height)),
            RunConfig(duration=duration, noise=NO_NOISE, faults=fault_set, priority=priority),
            np.random.default_rng(0),
        )
        _, a = _errors(result)
        airborne = (result.times >= 1.0 - 1e-9) & (result.states[:, 2] > 1e-3)
        actions = sorted({str(s) for s in np.array(result.safe_actions)[airborne] if s})
        touchdown = result.touchdown_speed
        print(
            f"  {label:42s} safe action {actions}; max att airborne "
            f"{math.degrees(a[airborne].max()):.2f} deg; touchdown "
            f"{'none' if touchdown is None else f'{touchdown:.3f} m/s'} "
            f"(free fall {math.sqrt(2 * 9.81 * height):.2f} m/s)"
        )


def _residual_flight(task):
    structure, disturbance, seed = task
    result = run(
        structure,
        Hover((0.0, 0.0, 1.0)),
        RunConfig(duration=30.0, start="ground", disturbances=disturbance),
        np.random.default_rng(seed),
    )
    window = result.times >= 25.0 - 1e-9
    error = result.states[window, 0:3] - result.reference_positions[window]
    return float(np.linalg.norm(error.mean(axis=0))), float(np.linalg.norm(error, axis=1).mean())


def residuals(jobs: int) -> None:
    print(
        "residuals: case1 default layout, 30 s hover at 1 m from the ground, shipped integral "
        "action, noise seeds 0-4, over [25, 30) s: |mean e| / mean |e| (mm)"
    )
    case1 = _case1()
    cases = [
        ("no disturbance", Disturbances()),
        ("wind 20 N along x", Disturbances(wind_force=(20.0, 0.0, 0.0))),
        ("payload 10 kg at 5 s", Disturbances(payload=Payload(10.0, (0.0, 0.0, 0.0), 5.0))),
    ]
    tasks = [(case1, d, seed) for _, d in cases for seed in range(5)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        figures = list(pool.map(_residual_flight, tasks))
    for k, (label, _) in enumerate(cases):
        rows = figures[5 * k : 5 * k + 5]
        print(
            f"  {label:22s} " + "  ".join(f"{r * 1e3:.2f}/{m * 1e3:.2f}" for r, m in rows)
            + f"   (largest |mean e| {max(r for r, _ in rows) * 1e3:.2f} mm)"
        )  # fmt: skip


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--priority", choices=tuple(PRIORITY_ORDERS), default=DEFAULT_PRIORITY.order
    )
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    priority = Priority(args.priority, DEFAULT_PRIORITY.margin)
    wall, load = time.perf_counter(), os.getloadavg()[0]
    print(f"allocation priority {priority.order} (margin {priority.margin:g})")
    if "faults" in args.sections:
        faults(priority, args.jobs)
    if "landing" in args.sections:
        landing(priority)
    if "safe" in args.sections:
        safe(priority)
    if "residuals" in args.sections:
        residuals(args.jobs)
    print(
        f"wall {time.perf_counter() - wall:.0f} s, CPU {_cpu():.0f} s, 1-min load {load:.1f} "
        f"at the start and {os.getloadavg()[0]:.1f} at the end"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
