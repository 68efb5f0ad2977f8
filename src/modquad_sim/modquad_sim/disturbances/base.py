"""The contract of an external disturbance (:class:`Disturbance`) and of its run in one flight
(:class:`DisturbanceProcess`).

A disturbance is a frozen, validated description (e.g. a constant wind). When a flight starts
(the simulator's load or reset) the simulator asks each one for a fresh process and from then on
only talks to the processes, the same way for every kind:

* ``wrench``: the external wrench the process adds now, (6,) [force N, **world** frame; torque
  N m, **structure** frame, about the mass centre], or None for none; the simulator sums them
  in list order and holds the sum until the next event;
* ``next_event_ns``: the sim time (ns) of the process's next change, or None; the simulator
  splits its batch of physics steps there, so the step that starts at or after it sees it;
* ``apply_due(now_ns, body)``: apply every change due at or before ``now_ns`` and return the
  body (mass properties) the dynamics use from now on (``body`` itself when they stay).

All in sim time, with random draws from the Generator handed to ``start``: lockstep runs stay
bit-identical for the seeds.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from modquad_sim.dynamics import StructureBody
from modquad_sim.errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]


class DisturbanceProcess(Protocol):
    """One disturbance during one flight (mutable; sim time in integer ns)."""

    @property
    def wrench(self) -> FloatArray | None:
        """(6,) force N (world) and torque N m (structure) acting now, or None."""
        ...

    @property
    def next_event_ns(self) -> int | None:
        """Sim time, ns, of the next change, or None when nothing changes any more."""
        ...

    def apply_due(self, now_ns: int, body: StructureBody) -> StructureBody:
        """Apply every change due at or before ``now_ns``; the body from now on."""
        ...


class Disturbance(Protocol):
    """A configured external effect on the structure (frozen, validated when built)."""

    def check_step(self, step_ns: int) -> None:
        """Raise :class:`~modquad_sim.errors.SimSettingsError` unless it can run with the
        physics step ``step_ns`` (ns).
        """
        ...

    def start(self, start_ns: int, rng: np.random.Generator) -> DisturbanceProcess:
        """A fresh process for a flight that starts at sim time ``start_ns`` (ns); random draws
        come from ``rng``.
        """
        ...


def vector3(value: Any, name: str, nonnegative: bool = False) -> tuple[float, float, float]:
    """``value`` as 3 finite floats (>= 0 each when ``nonnegative``); raises SimSettingsError."""
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SimSettingsError(f"{name} must be 3 numbers, got {value!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise SimSettingsError(f"{name} must be 3 finite numbers, got {value!r}")
    if nonnegative and min(values) < 0.0:
        raise SimSettingsError(f"{name} must be >= 0 per axis, got {value!r}")
    x, y, z = values
    return x, y, z


__all__ = ["Disturbance", "DisturbanceProcess", "vector3"]
