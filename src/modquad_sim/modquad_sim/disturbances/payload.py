"""A payload mass step at the structure's mass centre.

Payload: a body of mass ``m_p`` (kg) and principal moments ``I_p`` (kg m^2, about its own centre,
axes parallel to the structure's) fixed **at the structure's mass centre** from time ``t_p``
after the flight start: M' = M + m_p, J_S' = J_S + diag(I_p); the mass centre and the module
positions d_i do not move (an off-centre payload is not modelled). It joins without an impulse:
it moves with the structure's velocity when it is attached.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from modquad_sim.dynamics import StructureBody
from modquad_sim.errors import SimSettingsError

from .base import vector3

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Payload:
    """A payload fixed at the structure's mass centre from ``time`` on (module docstring).

    Attributes
    ----------
    mass : float
        m_p, kg (> 0).
    inertia : tuple of 3 floats
        Principal moments about the payload's centre, structure axes, kg m^2 (>= 0).
    time : float
        s after the flight start (>= 0).
    """

    mass: float
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0.0):
            raise SimSettingsError(f"payload mass must be finite and > 0 kg, got {self.mass!r}")
        object.__setattr__(
            self, "inertia", vector3(self.inertia, "payload inertia", nonnegative=True)
        )
        if not (math.isfinite(self.time) and self.time >= 0.0):
            raise SimSettingsError(f"payload time must be a finite time >= 0 s, got {self.time!r}")

    def added_to(self, mass: float, inertia: npt.ArrayLike) -> tuple[float, FloatArray]:
        """(M + m_p kg, J_S + diag(I_p) (3, 3) kg m^2) of a body of mass M and inertia J_S."""
        return mass + self.mass, np.asarray(inertia, dtype=np.float64) + np.diag(self.inertia)

    def check_step(self, step_ns: int) -> None:
        """Any physics step will do (the step that starts at or after ``time`` carries it)."""

    def start(self, start_ns: int, rng: np.random.Generator) -> _PayloadProcess:
        """Attached at ``start_ns`` + ``time`` (no draws)."""
        return _PayloadProcess(self, start_ns + round(self.time * 1e9))


class _PayloadProcess:
    """Waits for the attach time, then changes the body once."""

    def __init__(self, payload: Payload, attach_ns: int) -> None:
        self.payload = payload
        self.wrench: FloatArray | None = None
        self.next_event_ns: int | None = attach_ns

    def apply_due(self, now_ns: int, body: StructureBody) -> StructureBody:
        """The body with the payload once its time has come (same positions and max thrusts,
        so the module wrench map and the held wrench stay).
        """
        if self.next_event_ns is None or self.next_event_ns > now_ns:
            return body
        self.next_event_ns = None
        mass, inertia = self.payload.added_to(body.mass, body.inertia)
        return StructureBody(mass, inertia, body.positions, body.max_thrusts)


__all__ = ["Payload"]
