"""What faults and disturbances cost the simulator core: CPU-time real-time factors of case1
(n = 30, a 5 x 6 block) at 1 kHz physics with 100 Hz commands, calm vs. with a dead and a stuck
module, vs. with wind + gusts (sampled every 10 ms / every 1 ms) + a payload step.

    source ros2_ws/env.sh && python benchmarks/bench_sim_disturbances.py

The variants run interleaved, RUNS times each, and the medians are printed with the ratio to
calm from the same run (the machine may be shared: compare the ratios, not the factors).
"""

from __future__ import annotations

from pathlib import Path
import statistics
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for extra in ("src/modquad_common", "src/modquad_opt", "src/modquad_sim"):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_sim.disturbances import Disturbances, GustParams, Payload  # noqa: E402
from modquad_sim.faults import ModuleFault  # noqa: E402
from modquad_sim.simulation import hover_command, SimConfig, Simulator  # noqa: E402

RUNS = 7
SIM_SECONDS = 2.0


def variants(structure: FlightStructure) -> dict[str, SimConfig]:
    ids = [m.id for m in structure.modules]
    faults = (ModuleFault(ids[0], 0.5, "dead"), ModuleFault(ids[7], 1.0, "stuck"))

    def windy(period: float) -> Disturbances:
        gust = GustParams(
            force_std=(2.0, 2.0, 0.5), torque_std=(0.2, 0.2, 0.1), sample_period=period
        )
        return Disturbances(
            wind_force=(3.0, 0.0, 0.0), gust=gust, payload=Payload(2.0, (0.05, 0.05, 0.1), 1.0)
        )

    start = (0.0, 0.0, 50.0)
    return {
        "calm": SimConfig(initial_position=start),
        "2 faults": SimConfig(initial_position=start, faults=faults),
        "wind + gusts every 10 ms + payload": SimConfig(
            initial_position=start, disturbances=windy(0.01)
        ),
        "wind + gusts every 1 ms + payload": SimConfig(
            initial_position=start, disturbances=windy(0.001)
        ),
    }


def cpu_rtf(structure: FlightStructure, config: SimConfig) -> float:
    """Sim seconds per CPU second of SIM_SECONDS of hover with a new command every 10 ms."""
    sim = Simulator(structure, config, np.random.default_rng(0))
    command = hover_command(structure)
    cpu = time.process_time()
    for _ in range(round(SIM_SECONDS * 100)):
        sim.set_command(command, sim.time_ns)
        sim.advance(10_000_000)
    return SIM_SECONDS / (time.process_time() - cpu)


def main() -> None:
    case1 = load_inventory("case1")
    structure = FlightStructure(
        tuple(case1), np.array([[i % 6, i // 6] for i in range(len(case1))]), 0.4
    )
    configs = variants(structure)
    results: dict[str, list[float]] = {name: [] for name in configs}
    for _ in range(RUNS):
        for name, config in configs.items():
            results[name].append(cpu_rtf(structure, config))
    calm = statistics.median(results["calm"])
    print(
        f"simulator core, n = {structure.n}, 1 kHz physics, 100 Hz commands; "
        f"median of {RUNS} runs (CPU time)"
    )
    for name, rtfs in results.items():
        median = statistics.median(rtfs)
        print(
            f"  {name:36s} {median:6.1f}x real time per CPU second ({median / calm:5.2f} of calm)"
        )


if __name__ == "__main__":
    main()
