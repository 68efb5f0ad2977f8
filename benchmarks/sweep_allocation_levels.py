"""Every priority level of the lexicographic allocation against clarabel, on many seeded cases.

    source ros2_ws/env.sh && python benchmarks/sweep_allocation_levels.py [--cases 400]
        [--seeds 7 11 31] [--margin 0.05]

The unit test (``src/modquad_ctrl/test/test_ctrl_priority.py``) proves every level on 120 cases
of the seeded generator ``allocation_cases.random_cases``; this sweep runs the same checks
(``level_reference``: each level within [(1 - eps) s_k*, s_k*] of clarabel's s_k* and its
certified upper end above it, the fallback anchors, the refill, W F on the kept point, the
limits) on ``--cases`` cases per seed and both orders, the issue 15 line case included, and
prints every violation and the count. eps = margin + 1e-4 (2e-4 for the last level, which keeps
its maximum); 1e-6 of slack for clarabel's own accuracy.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO / "src/modquad_ctrl/test") not in sys.path:
    sys.path.append(str(REPO / "src/modquad_ctrl/test"))

from allocation_cases import line_case, random_cases  # noqa: E402
from level_reference import level_reference  # noqa: E402

from modquad_ctrl.priority import (  # noqa: E402
    allocate_limited,
    PRIORITY_MARGIN,
    PRIORITY_ORDERS,
    REFILL_RESOLUTION,
)
from modquad_ctrl.reachability import SEARCH_TOLERANCE  # noqa: E402

SLACK = 1e-6


def violations(case, result, margin: float) -> list[str]:
    """What of ``result`` disagrees with the SOCP references (empty: none)."""
    backoff = max(margin, SEARCH_TOLERANCE)
    reference = level_reference(case.allocator.matrix, case.limits, case.wrench, result, backoff)
    found = []
    for index, level in enumerate(reference.levels):
        last = index == len(reference.levels) - 1
        eps = (0.0 if last else backoff) + 2 * SEARCH_TOLERANCE
        if not (1 - eps) * level.best - SLACK <= level.kept <= level.best + SLACK:
            found.append(f"{level.name} kept {level.kept:.6g}, clarabel {level.best:.6g}")
        if level.bound < level.best - SLACK:
            found.append(f"{level.name} bound {level.bound:.6g} < clarabel {level.best:.6g}")
        if level.anchor_error > 1e-5 * (1.0 + case.weight):
            found.append(f"{level.name} anchor off by {level.anchor_error:.3g}")
        if not level.zero_rejected:
            found.append(f"{level.name}: anchor 0 rejected though clarabel reaches its point")
    shortfall = reference.refill_best - reference.refill
    if shortfall > max(2 * SEARCH_TOLERANCE * reference.refill_best, REFILL_RESOLUTION):
        found.append(f"refill {reference.refill:.6g}, clarabel {reference.refill_best:.6g}")
    if reference.refill > reference.refill_best + SLACK:
        found.append(f"refill {reference.refill:.6g} above clarabel {reference.refill_best:.6g}")
    if reference.wrench_error > 1e-8 * (1.0 + case.weight):
        found.append(f"W F off the kept point by {reference.wrench_error:.3g}")
    if reference.limit_excess > 0.0:
        found.append(f"a limit exceeded by {reference.limit_excess:.3g} N")
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=400)
    parser.add_argument("--seeds", type=int, nargs="+", default=[7, 11, 31])
    parser.add_argument("--margin", type=float, default=PRIORITY_MARGIN)
    args = parser.parse_args(argv)
    total = bad = unreachable = 0
    times = []
    for seed in args.seeds:
        cases = [line_case()] + random_cases(args.cases, seed)
        for order in PRIORITY_ORDERS:
            for case in cases:
                a = case.allocator
                start = time.perf_counter()
                result = allocate_limited(
                    a.matrix,
                    a.pseudo_inverse,
                    case.limits,
                    case.wrench,
                    up=case.up,
                    order=order,
                    margin=args.margin,
                )
                times.append(time.perf_counter() - start)
                total += 1
                if not result.levels:
                    continue
                unreachable += 1
                found = violations(case, result, args.margin)
                if found:
                    bad += 1
                    print(f"{order} {case.name} {result.status.value}: {'; '.join(found)}")
    print(
        f"margin {args.margin:g}: {total} allocations ({unreachable} out of reach, every level "
        f"checked), {bad} with a violation; cold call {np.median(times) * 1e3:.2f} ms median, "
        f"{np.percentile(times, 99) * 1e3:.2f} ms p99 wall"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
