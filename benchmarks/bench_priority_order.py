"""Which priority order an unreachable demand should be allocated in: weight_first vs
torque_first (modquad_ctrl.priority), measured on allocations and on closed-loop flights that
need no flight phases.

    source ros2_ws/env.sh && python benchmarks/bench_priority_order.py [--cases 400]
        [--margins 0.02 0.05 0.2]

Regimes and metrics, fixed before the first run:

* **allocations**: issue 15's 29 + 1 line and the unreachable cases of the seeded generator
  ``src/modquad_ctrl/test/allocation_cases.py`` (``--cases`` cases, seed 2026, n = 4..30, tilt up
  to 30 deg; the reachable "binding" ones are left out). Per order: the median and 10th
  percentile of the final fraction kept of each level (weight support along world z, torque,
  lateral force) and the share of cases keeping >= 99 % of the weight / of the torque.
* **flights** (ROS-free runner, no noise, trimmed in the air on a 5 m hover):
  F1 case1, every module weak at 50 % from 1 s (900 of 990 N: the weight is not carried), 3 s;
  F2 case1, every module weak at 58 % from 1 s (barely carried), 3 s;
  F3 the 29 + 1 line (40 N each, 90 kg), rolled 9 deg at the start, 4 s;
  F4 the 29 + 1 line at 85 % of its thrust, rolled 5 deg at the start, 4 s.
  Per flight: the largest attitude error from 0.5 s after the event on, the height lost at the
  end and the final vertical speed.
* **decision rule**: an order wins a flight when its largest attitude error stays below
  10 deg and it ends higher (less height lost, 1 cm resolution) than the other order; the
  default is the order that wins more flights (a tie: weight_first, which never trades the
  weight support for torque). The margin table is weight_first with ``--margins``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for extra in ("src/modquad_ctrl/test",):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

from allocation_cases import line_case, random_cases  # noqa: E402

from modquad_bringup.runner import NO_NOISE, run, RunConfig  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.module_model import Module  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_ctrl.priority import allocate_limited, Priority, PRIORITY_MARGIN  # noqa: E402
from modquad_ctrl.trajectories import euler_quaternion, Hover, Reference  # noqa: E402
from modquad_sim.faults import ModuleFault  # noqa: E402
from modquad_sim.metrics import quaternion_angle  # noqa: E402

ORDERS = ("weight_first", "torque_first")
HEIGHT = 5.0


@dataclass(frozen=True)
class RolledStart:
    """A 5 m hover whose reference at t = 0 only is rolled by ``roll`` rad: the runner trims
    the structure on it, so the controller starts with that roll error.
    """

    roll: float

    def sample(self, t: float) -> Reference:
        reference = Hover((0.0, 0.0, HEIGHT)).sample(t)
        if t > 0.0:
            return reference
        return replace(reference, quaternion=euler_quaternion(self.roll, 0.0, 0.0))


def _line(scale: float = 1.0) -> FlightStructure:
    modules = tuple(
        Module(f"m{i + 1}", 3.0, (0.07, 0.07, 0.0333), 40.0 * scale) for i in range(30)
    )
    cells = np.array([[i, 0] for i in range(29)] + [[0, 1]])
    return FlightStructure(modules, cells, 0.4)


def _case1() -> FlightStructure:
    return FlightStructure(
        load_inventory("case1"), np.array([[i % 6, i // 6] for i in range(30)]), 0.4
    )


def _weak(structure: FlightStructure, factor: float) -> tuple[ModuleFault, ...]:
    return tuple(ModuleFault(m.id, 1.0, "weak", factor) for m in structure.modules)


FLIGHTS = {
    "F1 case1 weak 50 %": (_case1, lambda s: _weak(s, 0.5), Hover((0.0, 0.0, HEIGHT)), 3.0, 1.0),
    "F2 case1 weak 58 %": (_case1, lambda s: _weak(s, 0.58), Hover((0.0, 0.0, HEIGHT)), 3.0, 1.0),
    "F3 line rolled 9 deg": (_line, lambda s: (), RolledStart(np.radians(9.0)), 4.0, 0.0),
    "F4 line 85 % rolled 5 deg": (
        lambda: _line(0.85),
        lambda s: (),
        RolledStart(np.radians(5.0)),
        4.0,
        0.0,
    ),
}


def allocation_table(count: int) -> None:
    cases = [line_case()] + random_cases(count, seed=2026)
    print(f"allocations: 29 + 1 line + {count} generator cases (seed 2026), unreachable ones")
    print(
        "order          cases  weight med/p10  torque med/p10  lateral med/p10  "
        "weight>=99%  torque>=99%  median ms"
    )
    for order in ORDERS:
        fractions, times = [], []
        for case in cases:
            a = case.allocator
            start = time.perf_counter()
            result = allocate_limited(
                a.matrix, a.pseudo_inverse, case.limits, case.wrench, up=case.up, order=order
            )
            times.append(time.perf_counter() - start)
            if result.levels:
                by_name = {level.name: level.fraction for level in result.levels}
                fractions.append([by_name["weight"], by_name["torque"], by_name["lateral"]])
        f = np.array(fractions)
        cells = "  ".join(
            f"{np.median(f[:, k]):6.3f}/{np.percentile(f[:, k], 10):6.3f}" for k in range(3)
        )
        print(
            f"{order:13s}  {len(f):5d}  {cells}  {np.mean(f[:, 0] >= 0.99):10.0%}  "
            f"{np.mean(f[:, 1] >= 0.99):10.0%}  {np.median(times) * 1e3:9.2f}"
        )
    line = cases[0]
    for order in ORDERS:
        a = line.allocator
        result = allocate_limited(
            a.matrix, a.pseudo_inverse, line.limits, line.wrench, up=line.up, order=order
        )
        print(
            f"  29 + 1 line, {order}: status {result.status.value}, Fz {result.wrench[2]:.1f} of "
            f"{line.weight:.1f} N, roll torque {result.wrench[3]:.2f} of {line.wrench[3]:.0f} N m"
        )


def fly(name: str, order: str, margin: float) -> tuple[float, float, float, str]:
    """(max attitude error deg, height lost m, final vz m/s, statuses) of one flight."""
    make, faults, trajectory, duration, event = FLIGHTS[name]
    structure = make()
    config = RunConfig(
        duration=duration,
        noise=NO_NOISE,
        faults=faults(structure),
        priority=Priority(order, margin),
    )
    result = run(structure, trajectory, config, np.random.default_rng(0))
    t = result.times
    attitude = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    after = t >= event + 0.5
    statuses = sorted(set(np.array(result.statuses)))
    return (
        float(np.degrees(attitude[after].max())),
        HEIGHT - float(result.states[-1, 2]),
        float(result.states[-1, 5]),
        ",".join(statuses),
    )


def flight_table(margins: list[float]) -> None:
    print(
        "\nflights (runner, no noise): max attitude error from 0.5 s after the event, height "
        "lost at the end, final vz"
    )
    print(
        "flight                      order          margin  att max deg  lost m   vz m/s  statuses"
    )
    wins = dict.fromkeys(ORDERS, 0)
    for name in FLIGHTS:
        rows = {}
        for order in ORDERS:
            rows[order] = fly(name, order, PRIORITY_MARGIN)
            att, lost, vz, statuses = rows[order]
            print(
                f"{name:27s} {order:13s}  {PRIORITY_MARGIN:6.2f}  {att:11.3f}  {lost:6.2f}  "
                f"{vz:7.2f}  {statuses}"
            )
        for margin in margins:
            if margin == PRIORITY_MARGIN:
                continue
            att, lost, vz, statuses = fly(name, "weight_first", margin)
            print(
                f"{name:27s} {'weight_first':13s}  {margin:6.2f}  {att:11.3f}  {lost:6.2f}  "
                f"{vz:7.2f}  {statuses}"
            )
        a, b = ORDERS
        for winner, loser in ((a, b), (b, a)):
            ok = rows[winner][0] < 10.0
            if ok and rows[winner][1] < rows[loser][1] - 0.01:
                wins[winner] += 1
        print()
    best = max(ORDERS, key=lambda order: (wins[order], order == "weight_first"))
    print(f"flights won: {wins}; by the rule: {best}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=400)
    parser.add_argument("--margins", type=float, nargs="*", default=[0.02, 0.05, 0.2])
    args = parser.parse_args(argv)
    allocation_table(args.cases)
    flight_table(args.margins)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
