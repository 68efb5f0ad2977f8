"""The take-off criteria of issue 15 for regime d2, checked flight by flight against d1.

Fixed with the issue, before the flights were looked at: in regime d2 (max thrusts x 0.7,
thrust_limited allocation) every structure flown with every noise seed

1. lifts off within :data:`LIFT_OFF_LIMIT` s (true z above its start + 0.05 m),
2. commands no thrust above a module's available max thrust (+ 1e-6 N) during the whole flight,
3. has a position RMS (after the take-off window) at most :data:`RMS_RATIO_LIMIT` times that of
   the d1 flight (min_norm with clipping) of the same structure and noise seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from .flight_metrics import FlightFigures

#: s: the latest lift-off of a d2 flight.
LIFT_OFF_LIMIT = 1.0
#: d2 position RMS / d1 position RMS, per structure and noise seed.
RMS_RATIO_LIMIT = 1.05


@dataclass(frozen=True)
class CriterionRow:
    """One (structure, seed) pair of d2 against d1 and which criteria it meets."""

    label: str
    seed: int
    lift_off_time: float | None
    over_limit_samples: int
    position_rms: float
    reference_rms: float

    @property
    def ratio(self) -> float:
        """d2 position RMS / d1 position RMS (inf when d1's is 0)."""
        return self.position_rms / self.reference_rms if self.reference_rms > 0 else math.inf

    @property
    def lifts_off(self) -> bool:
        return self.lift_off_time is not None and self.lift_off_time <= LIFT_OFF_LIMIT

    @property
    def within_limits(self) -> bool:
        return self.over_limit_samples == 0

    @property
    def tracks(self) -> bool:
        return self.ratio <= RMS_RATIO_LIMIT

    @property
    def passed(self) -> bool:
        return self.lifts_off and self.within_limits and self.tracks


def takeoff_criteria(
    labels: Sequence[str],
    seeds: Sequence[int],
    d2: Sequence[Sequence[FlightFigures]],
    d1: Sequence[Sequence[FlightFigures]],
) -> list[CriterionRow]:
    """Rows of every structure (``labels``) x noise seed (``seeds``); ``d2[s][k]`` and
    ``d1[s][k]`` are the figures of structure s flown with seed k in the two regimes.
    """
    rows = []
    for s, label in enumerate(labels):
        for k, seed in enumerate(seeds):
            flight, baseline = d2[s][k], d1[s][k]
            rows.append(
                CriterionRow(
                    label,
                    int(seed),
                    flight.lift_off_time,
                    flight.over_limit_samples,
                    flight.position_rms,
                    baseline.position_rms,
                )
            )
    return rows


def summary(rows: Sequence[CriterionRow]) -> str:
    """One line: how many flights meet each criterion, e.g.
    ``d2: 50/50 lift off within 1 s, 50/50 with 0 over-limit commands, 48/50 pos RMS <= 1.05 x
    d1 (worst 1.12: default seed 4)``.
    """
    total = len(rows)
    worst = max(rows, key=lambda r: r.ratio) if rows else None
    late = max(rows, key=lambda r: math.inf if r.lift_off_time is None else r.lift_off_time)
    parts = [
        f"{sum(r.lifts_off for r in rows)}/{total} lift off within {LIFT_OFF_LIMIT:g} s "
        f"(latest {_time(late.lift_off_time)}: {late.label} seed {late.seed})",
        f"{sum(r.within_limits for r in rows)}/{total} with 0 over-limit commands "
        f"(most {max(r.over_limit_samples for r in rows)})",
        f"{sum(r.tracks for r in rows)}/{total} pos RMS <= {RMS_RATIO_LIMIT:g} x d1"
        + (f" (worst {worst.ratio:.3f}: {worst.label} seed {worst.seed})" if worst else ""),
    ]
    return "d2: " + ", ".join(parts)


def _time(value: float | None) -> str:
    return "never" if value is None else f"{value:.2f} s"


__all__ = [
    "CriterionRow",
    "LIFT_OFF_LIMIT",
    "RMS_RATIO_LIMIT",
    "summary",
    "takeoff_criteria",
]
