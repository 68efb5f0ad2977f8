"""Cost of the controller node's /module_states path per message, case1 (30 modules).

    python benchmarks/bench_module_states.py [--runs 7] [--cycles 2000]

Per cycle: the availability of a /module_states sample, ``set_availability`` and the allocation
(or one controller ``step``, hover on the reference). ``rebuilt`` is the old node path (a new
ModuleAvailability per message, so the allocator re-prepares every cycle); ``kept`` the node's path
(``updated_availability``: the same object while health, available thrusts and stuck modules'
frozen forces are unchanged). Samples: every module healthy, the actuators moving. Prints the
median over runs of the median cycle time, us, with the hover-wrench allocation alone and with
a whole controller step.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import statistics
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for extra in ("src/modquad_common", "src/modquad_opt", "src/modquad_sim", "src/modquad_ctrl"):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

from modquad_common.body_state import make_state  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_ctrl.controller import Controller, ControlParams  # noqa: E402
from modquad_ctrl.fault_tolerant import ModuleAvailability, updated_availability  # noqa: E402
from modquad_ctrl.trajectories import Hover  # noqa: E402


def cycle_time(
    structure: FlightStructure, kept: bool, cycles: int, seed: int, whole_step: bool
) -> float:
    """Median s of one /module_states cycle: + a controller step (``whole_step``) or + the
    allocation of the hover wrench only.
    """
    rng = np.random.default_rng(seed)
    n = structure.n
    controller = Controller(ControlParams.from_structure(structure))
    reference = Hover((0.0, 0.0, 1.0)).sample(0.0)
    state = make_state(reference.position, np.zeros(3), reference.quaternion, np.zeros(3))
    available = structure.max_thrusts.copy()
    health = np.zeros(n, dtype=np.int64)
    actuators = np.column_stack(
        (rng.uniform(-0.1, 0.1, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(1.0, 3.0, n))
    )
    hover_wrench = np.array([0.0, 0.0, structure.total_mass * 9.81, 0.0, 0.0, 0.0])
    times = []
    for _ in range(cycles):
        moved = actuators + rng.normal(0.0, 1e-3, actuators.shape)
        start = time.perf_counter()
        if kept:
            availability = updated_availability(controller.availability, available, health, moved)
        else:
            availability = ModuleAvailability.from_states(available, health, moved)
        controller.set_availability(availability)
        if whole_step:
            controller.step(state, reference, 0.01)
        else:
            controller.allocator.allocate(hover_wrench, controller.availability)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--cycles", type=int, default=2000)
    args = parser.parse_args()
    cells = np.array([[i % 6, i // 6] for i in range(30)])
    structure = FlightStructure(load_inventory("case1"), cells, 0.4)
    print(f"case1 ({structure.n} modules), median of {args.runs} runs x {args.cycles} cycles")
    for whole_step, label in ((False, "availability + allocate"), (True, "availability + step")):
        medians: dict[str, list[float]] = {"rebuilt": [], "kept": []}
        for run in range(args.runs):
            for name in medians:  # interleaved: the shared machine's load hits both alike
                medians[name].append(
                    cycle_time(structure, name == "kept", args.cycles, run, whole_step)
                )
        rebuilt, kept = (statistics.median(medians[k]) for k in ("rebuilt", "kept"))
        print(
            f"{label:24s} rebuilt per message {rebuilt * 1e6:7.1f} us, kept {kept * 1e6:7.1f} us,"
            f" ratio {rebuilt / kept:5.2f}"
        )


if __name__ == "__main__":
    main()
