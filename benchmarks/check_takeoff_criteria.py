"""Check the d2 take-off criteria of issue 15 before a full ``reproduce.sh`` run.

    source ros2_ws/env.sh && nice -n 10 python benchmarks/check_takeoff_criteria.py [--jobs 2]
        [--seeds 0 1 2 3 4] [--duration 30] [--priority weight_first|torque_first]

Flies regimes d1 and d2 of the study (``modquad_bringup.evaluation.study``) with the Table I
structures of ``reproduce.sh`` (case1, GA1 seed 1, random-layout seed 7, the lambda3 layouts)
and the same noise seeds and flight length, and prints for every structure x seed the d2
lift-off time, its over-limit commands over the whole flight and its position RMS (after the
take-off window) over d1's, then the one-line summary of
:mod:`modquad_bringup.evaluation.criteria`. ``--priority`` flies d2 with that allocation
priority order (the order measurement of issue 15; d1, min_norm, has none). Exit status 1 when
a criterion fails. Also prints wall and CPU time and the 1-min load.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import os
import resource
import sys
import time

from modquad_bringup.evaluation import criteria, study
from modquad_common.inventory import load_inventory
from modquad_ctrl.priority import DEFAULT_PRIORITY, Priority, PRIORITY_ORDERS


def _cpu_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument(
        "--priority", choices=tuple(PRIORITY_ORDERS), default=DEFAULT_PRIORITY.order
    )
    args = parser.parse_args(argv)
    wall, load = time.perf_counter(), os.getloadavg()[0]
    structures, planned = study.sample_structures(load_inventory("case1"), 1, 7)
    sampled = structures + planned
    flown = [s.structure for s in sampled]
    regimes = {r.key: r for r in study.available_regimes()[0]}
    order = (("priority", Priority(args.priority, DEFAULT_PRIORITY.margin)),)
    regimes["d2"] = replace(regimes["d2"], run_options=regimes["d2"].run_options + order)
    print(f"d2 allocation priority {args.priority}")
    results = {
        key: study.fly_regime(regimes[key], flown, args.seeds, args.duration, (), args.jobs)
        for key in ("d1", "d2")
    }
    rows = criteria.takeoff_criteria(
        [s.label for s in sampled], args.seeds, results["d2"].figures, results["d1"].figures
    )
    print("structure        seed  lift-off (s)  over-limit  pos RMS d2 / d1 (m)       ratio")
    for row in rows:
        lift = "never" if row.lift_off_time is None else f"{row.lift_off_time:.2f}"
        mark = "" if row.passed else "   FAIL"
        print(
            f"{row.label:16s} {row.seed:4d}  {lift:>12s}  {row.over_limit_samples:10d}  "
            f"{row.position_rms:.4f} / {row.reference_rms:.4f}  {row.ratio:10.3f}{mark}"
        )
    print(criteria.summary(rows))
    print(
        f"wall {time.perf_counter() - wall:.0f} s, CPU {_cpu_seconds():.0f} s, "
        f"1-min load {load:.1f} at the start and {os.getloadavg()[0]:.1f} at the end"
    )
    return 0 if all(row.passed for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
