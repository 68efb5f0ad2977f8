"""Constant wind: a force in the world frame and a torque in the structure frame (module
docstring of :mod:`modquad_sim.disturbances`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from modquad_sim.dynamics import StructureBody

from .base import vector3

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Wind:
    """A constant external wrench.

    Attributes
    ----------
    force : tuple of 3 floats
        N, world frame (wind blows in the world).
    torque : tuple of 3 floats
        N m, structure frame, about the mass centre.
    """

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", vector3(self.force, "wind_force"))
        object.__setattr__(self, "torque", vector3(self.torque, "wind_torque"))

    @property
    def wrench(self) -> FloatArray:
        """(6,) force N (world), torque N m (structure)."""
        return np.array(self.force + self.torque)

    @property
    def active(self) -> bool:
        """True when any component is non-zero."""
        return bool(np.any(self.wrench != 0.0))

    def check_step(self, step_ns: int) -> None:
        """Any physics step will do."""

    def start(self, start_ns: int, rng: np.random.Generator) -> _WindProcess:
        """The constant wrench from the flight start on (no draws)."""
        return _WindProcess(self.wrench)


class _WindProcess:
    """A wrench that never changes."""

    def __init__(self, wrench: FloatArray) -> None:
        self.wrench: FloatArray | None = wrench
        self.next_event_ns: int | None = None

    def apply_due(self, now_ns: int, body: StructureBody) -> StructureBody:
        """Nothing is ever due."""
        return body


__all__ = ["Wind"]
