"""What one reproduce run hands from the studies (:mod:`.study`) to the document
(:mod:`.report`) and its figures (:mod:`.figures`): frozen, typed records, no bare dicts.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import platform
import time

import numpy as np

from .fault_tolerance import SingleLossTolerance
from .study import (
    ConvergenceCase,
    DeadModuleFlight,
    LargeRow,
    OptimalityRow,
    RankedLayout,
    RegimeResult,
    SampledStructure,
)


@dataclass(frozen=True)
class Plan:
    """Sizes and seeds of one reproduce run (full or quick)."""

    mode: str
    convergence_seeds: tuple[int, ...]
    table_ga_seeds: tuple[int, ...]
    random_layout_seed: int
    noise_seeds: tuple[int, ...]
    flight_duration: float
    optimality_sizes: tuple[int, ...]
    inventories_per_n: dict[int, int]
    seeds_per_inventory: dict[int, int]
    large: tuple[tuple[int, str], ...]
    large_seeds: tuple[int, ...]
    layout_generations: tuple[int, ...] = (10, 20, 40)
    fig6_structures: int = 4


@dataclass(frozen=True)
class RunEnvironment:
    """Where and when a run ran: versions, machine, date, worker processes (and what ran
    them: local processes or a Dask cluster), 1-min load.
    """

    python: str
    numpy: str
    scipy: str
    matplotlib: str
    machine: str
    date: str
    jobs: int
    load_start: float
    load_end: float = float("nan")
    scheduler: str = "local processes"
    cpu_features: str = ""

    @classmethod
    def here(cls, jobs: int) -> RunEnvironment:
        """This machine now (``load_end`` is set when the run ends)."""
        import matplotlib
        import scipy

        return cls(
            python=platform.python_version(),
            numpy=np.__version__,
            scipy=scipy.__version__,
            matplotlib=matplotlib.__version__,
            machine=f"{platform.machine()}, {os.cpu_count()} logical CPUs, "
            f"{platform.system()} {platform.release()}",
            date=time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            jobs=jobs,
            load_start=os.getloadavg()[0],
            cpu_features=_simd_features(),
        )


def _simd_features() -> str:
    """The widest SIMD targets numpy dispatches to on this CPU (they decide which kernels the
    fitness sums run, and so the last bits of a seeded GA's decisions).
    """
    try:
        from numpy._core._multiarray_umath import (  # type: ignore[import-not-found]
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:  # numpy's private module moved: say so rather than guess
        return "unknown"
    enabled = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
    return ", ".join(enabled) or "baseline only"


@dataclass(frozen=True, eq=False)
class StudyResults:
    """Everything ``docs/results.md`` and its figures are made from.

    Attributes
    ----------
    plan, environment : the run's sizes and seeds, and where it ran.
    five : Fig. 3 layouts, best first.
    convergence : Fig. 5, one case per inventory (case1, case2).
    structures : the Table I structures in fitness order (worst first).
    planned : the layouts planned with lambda3 > 0 (flown after ``structures``).
    regimes : one result per regime flown, structures in the order of :attr:`flown`.
    regimes_missing : why some regimes are not flown (None: all are).
    optimality_rows, exhaustive_times : Fig. 7 rows and the exhaustive wall times (s) per n.
    large : Fig. 7's large-n rows.
    timings : wall time (s) of each section in run order, and "total".
    timings_cpu : CPU time (s) of the run and its worker processes.
    tolerance : single-module-loss hover margins of every flown structure (order of
        :attr:`flown`).
    dead_module_flights : the flown single losses (structure indices into :attr:`flown`).
    """

    plan: Plan
    environment: RunEnvironment
    five: tuple[RankedLayout, ...]
    convergence: tuple[ConvergenceCase, ...]
    structures: tuple[SampledStructure, ...]
    planned: tuple[SampledStructure, ...]
    regimes: tuple[RegimeResult, ...]
    regimes_missing: str | None
    optimality_rows: tuple[OptimalityRow, ...]
    exhaustive_times: dict[int, list[float]]
    large: tuple[LargeRow, ...]
    timings: dict[str, float]
    timings_cpu: float
    tolerance: tuple[SingleLossTolerance, ...] = ()
    dead_module_flights: tuple[DeadModuleFlight, ...] = ()

    @property
    def flown(self) -> tuple[SampledStructure, ...]:
        """Every structure flown: :attr:`structures`, then :attr:`planned`."""
        return self.structures + self.planned
