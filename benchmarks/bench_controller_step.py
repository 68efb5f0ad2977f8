"""Per-period cost of the controller core (phases + reference governor + allocation), issue 15.

    source ros2_ws/env.sh && nice -n 10 python benchmarks/bench_controller_step.py [--runs 3]

At 10x real time a control period has 1 ms of wall time (issue 19), so what the controller
spends per /odom matters. Flights of the ROS-free runner (``modquad_bringup.runner``, the same
core as controller_node), each ``Controller.step`` call timed (time.perf_counter, the
simulator's time left out):

* case1 (30 modules, the default layout) hovering (the fast path: no limit binds);
* case1 at 0.7 of its max thrusts on the study's aggressive reference from the ground (regime
  d2: limits bind, the governor certifies the feed-forward when they do), governor on and off;
* the 6 x 5 case1 block at 0.65 of its max thrusts on the aggressive reference (the governor
  scales the feed-forward in a fifth of the periods), governor on and off.

Prints per flight the median, p99 and max per call (us) over all calls of ``--runs`` flights
(the per-run medians too), the share of periods out of reach (the governor cut the
feed-forward, or the allocation cut a level) and the median cost of those periods; wall, CPU and
1-min load. Compare within one run (the machine is shared).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import resource
import sys
import time

import numpy as np

from modquad_bringup.evaluation.study import AGGRESSIVE, with_max_thrust_factor
from modquad_bringup.runner import run, RunConfig
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl import controller as controller_module
from modquad_ctrl.trajectories import Hover
from modquad_opt.planner import plan, PlannerSettings


def _timed_run(structure, trajectory, config) -> tuple[np.ndarray, np.ndarray]:
    """(per-call seconds of Controller.step, whether the governor cut the feed-forward)."""
    original = controller_module.Controller.step
    times: list[float] = []
    cut: list[bool] = []

    def step(self, state, reference, dt):
        start = time.perf_counter()
        out = original(self, state, reference, dt)
        times.append(time.perf_counter() - start)
        cut.append(out.feedforward_scale < 1.0 or out.status.value != "ok")
        return out

    controller_module.Controller.step = step  # type: ignore[method-assign]
    try:
        run(structure, trajectory, config, np.random.default_rng(0))
    finally:
        controller_module.Controller.step = original  # type: ignore[method-assign]
    return np.array(times), np.array(cut)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args(argv)
    wall, load = time.perf_counter(), os.getloadavg()[0]
    default = plan(load_inventory("case1"), PlannerSettings(seed=1)).structure
    block_modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * 0.65) for m in load_inventory("case1")
    )
    block = FlightStructure(block_modules, np.array([[i % 6, i // 6] for i in range(30)]), 0.4)
    ground = RunConfig(duration=args.duration, start="ground")
    air = RunConfig(duration=args.duration)
    flights = [
        ("case1 hover (fast path)", default, Hover((0.0, 0.0, 1.0)), ground),
        ("case1 x 0.7, aggressive, governor", with_max_thrust_factor(default, 0.7), AGGRESSIVE,
         ground),
        ("case1 x 0.7, aggressive, no governor", with_max_thrust_factor(default, 0.7),
         AGGRESSIVE, dataclasses.replace(ground, governor=False)),
        ("block x 0.65, aggressive, governor", block, AGGRESSIVE, air),
        ("block x 0.65, aggressive, no governor", block, AGGRESSIVE,
         dataclasses.replace(air, governor=False)),
    ]  # fmt: skip
    print(
        f"{'flight':40s} {'median us':>10s} {'p99 us':>8s} {'max us':>8s} {'cut':>6s} "
        f"{'cut median us':>14s}"
    )
    for label, structure, trajectory, config in flights:
        samples, medians, cuts = [], [], []
        for _ in range(args.runs):
            times, cut = _timed_run(structure, trajectory, config)
            samples.append(times)
            medians.append(float(np.median(times)))
            cuts.append(cut)
        every = np.concatenate(samples) * 1e6
        cut = np.concatenate(cuts)
        cut_median = f"{np.median(every[cut]):14.1f}" if cut.any() else f"{'-':>14s}"
        print(
            f"{label:40s} {np.median(every):10.1f} {np.percentile(every, 99):8.1f} "
            f"{every.max():8.0f} {cut.mean():6.1%} {cut_median}   (per-run medians "
            f"{', '.join(f'{m * 1e6:.1f}' for m in medians)} us)"
        )
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        f"wall {time.perf_counter() - wall:.1f} s, CPU {usage.ru_utime + usage.ru_stime:.1f} s, "
        f"1-min load {load:.1f} at the start and {os.getloadavg()[0]:.1f} at the end"
    )
    return 0 if math.isfinite(wall) else 1


if __name__ == "__main__":
    sys.exit(main())
