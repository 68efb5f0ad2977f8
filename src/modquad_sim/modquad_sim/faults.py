"""Module faults: what can break in a module, when, and what it leaves the module able to give.

A :class:`ModuleFault` names a module (its ``Module.id``), a sim time and a kind:

* ``dead``: the module gives no thrust from then on (its thrust state drops to 0 at once: a
  broken propeller or a cut power line, the worst case for the controller, not a spin-down
  through the thrust lag); it keeps its mass and inertia (dead weight).
* ``weak``: its max thrust becomes ``factor * max_thrust`` (factor in [0, 1)); a thrust state
  above the new cap drops to it at once, and commands are saturated to it from then on.
* ``stuck``: its actuator (tilt, twist, thrust) freezes at its state at that instant and keeps
  pushing with that force, whatever it is commanded.

A later fault of the same module replaces the earlier one (e.g. weak, then dead), except that a
dead module stays dead. The simulator applies a fault at the first physics step that starts at
or after its time (:class:`modquad_sim.simulation.Simulator`).

Health codes are :class:`modquad_common.health.Health` (the constants of
``modquad_msgs/msg/ModuleStateArray``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from modquad_common.health import Health
from modquad_common.limits import quote
from modquad_common.stamps import NS_PER_S

from .errors import SimulationError

FloatArray = npt.NDArray[np.float64]

#: The fault kinds, as written in parameters and in the InjectFault service.
FAULT_KINDS = ("dead", "weak", "stuck")

#: Latest accepted fault time, s (after the flight start, or of sim time for ``at_time``):
#: about 11.6 days of flight, far beyond any run, and its ns count fits an int64 with margin.
MAX_FAULT_TIME = 1e6


class FaultError(SimulationError):
    """A fault is unusable: unknown kind or module, factor out of range, bad time or syntax."""


#: Health code each fault kind leaves a module with.
HEALTH_OF_KIND = {"dead": Health.DEAD, "weak": Health.WEAK, "stuck": Health.STUCK}


@dataclass(frozen=True)
class ModuleFault:
    """One module fault.

    Attributes
    ----------
    module_id : str
        ``Module.id`` of the failing module in the flown structure.
    time : float
        When it strikes, s of sim time after the start of the flight (the structure's load or
        the last reset of the :class:`~modquad_sim.simulation.Simulator`); >= 0.
    kind : str
        ``"dead"``, ``"weak"`` or ``"stuck"``.
    factor : float
        weak: remaining fraction of max thrust, in [0, 1); must be 0 for dead and stuck.
    """

    module_id: str
    time: float
    kind: str
    factor: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.module_id, str) or not self.module_id.strip():
            raise FaultError(f"a fault needs a module id (Module.id), got {quote(self.module_id)}")
        if self.kind not in FAULT_KINDS:
            raise FaultError(
                f"fault kind must be one of {', '.join(FAULT_KINDS)}, got {quote(self.kind)}"
            )
        time, factor = float(self.time), float(self.factor)
        if not (math.isfinite(time) and 0.0 <= time <= MAX_FAULT_TIME):
            raise FaultError(
                f"fault time must be a finite sim time >= 0 s and <= MAX_FAULT_TIME = "
                f"{MAX_FAULT_TIME:g} s after the flight start, got {quote(self.time)}"
            )
        if self.kind == "weak" and not (math.isfinite(factor) and 0.0 <= factor < 1.0):
            raise FaultError(f"a weak fault needs a factor in [0, 1), got {quote(self.factor)}")
        if self.kind != "weak" and factor != 0.0:
            raise FaultError(f"a {self.kind} fault takes no factor, got {quote(self.factor)}")
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "factor", factor)

    @property
    def health(self) -> Health:
        """Health code the fault leaves the module with."""
        return HEALTH_OF_KIND[self.kind]

    def describe(self) -> str:
        """One line for logs, e.g. ``m03 weak (40 % of max thrust) at t = 5.000 s``."""
        detail = f" ({100.0 * self.factor:g} % of max thrust)" if self.kind == "weak" else ""
        return f"{self.module_id} {self.kind}{detail} at t = {self.time:.3f} s"


def flight_time_of(at_time: float, flight_start_ns: int, now_ns: int) -> float:
    """The time after the flight start, s, of a fault requested at sim time ``at_time`` s
    (``~/inject_fault``: negative = now), given the flight start and the sim time now (int ns).

    Raises :class:`FaultError` for a NaN/inf ``at_time``, one above :data:`MAX_FAULT_TIME` or
    one in the past. The sim time is rounded to integer ns first and divided once (correctly
    rounded), so ``at_time = MAX_FAULT_TIME`` -- the documented maximum -- is accepted.
    """
    if not (math.isfinite(at_time) and at_time <= MAX_FAULT_TIME):
        raise FaultError(
            f"at_time must be a finite sim time <= {MAX_FAULT_TIME:g} s (MAX_FAULT_TIME; "
            f"negative = now), got {at_time}"
        )
    if at_time < 0.0:
        return (now_ns - flight_start_ns) / NS_PER_S
    at_ns = round(at_time * NS_PER_S)
    if at_ns < now_ns:
        raise FaultError(
            f"at_time {at_time:.6g} s is in the past (sim time {now_ns / NS_PER_S:.6g} s); "
            "a negative at_time means now"
        )
    return (at_ns - flight_start_ns) / NS_PER_S


def parse_fault(text: str) -> ModuleFault:
    """A fault of the parameter syntax ``"id:time:kind[:factor]"`` (time s after the flight
    start), e.g. ``"m03:5.0:dead"`` or ``"m07:2.5:weak:0.4"``. Raises :class:`FaultError` with
    the reason.
    """
    parts = [part.strip() for part in str(text).split(":")]
    if len(parts) not in (3, 4):
        raise FaultError(
            f"fault {quote(text)} must read id:time:kind[:factor], "
            "e.g. m03:5.0:dead or m07:2.5:weak:0.4"
        )
    module_id, time_text, kind = parts[:3]
    if kind == "weak" and len(parts) != 4:
        raise FaultError(
            f"fault {quote(text)}: a weak fault needs a factor in [0, 1), "
            f"e.g. {module_id}:{time_text}:weak:0.5"
        )
    try:
        time = float(time_text)
        factor = float(parts[3]) if len(parts) == 4 else 0.0
    except ValueError:
        raise FaultError(f"fault {quote(text)}: time and factor must be numbers") from None
    try:
        return ModuleFault(module_id, time, kind, factor)
    except FaultError as error:
        raise FaultError(f"fault {quote(text)}: {error}") from None


def parse_faults(texts: Sequence[str]) -> tuple[ModuleFault, ...]:
    """Faults of a list of ``"id:time:kind[:factor]"`` strings (see :func:`parse_fault`); blank
    entries are skipped (a ROS string-array parameter cannot be empty).
    """
    return tuple(parse_fault(text) for text in texts if str(text).strip())


def available_max_thrusts(
    max_thrusts: npt.ArrayLike,
    health: npt.ArrayLike,
    factors: npt.ArrayLike,
    frozen_thrusts: npt.ArrayLike,
) -> FloatArray:
    """Largest thrust (n,) N each module can give now: max_thrust (HEALTHY), factor * max_thrust
    (WEAK), 0 (DEAD), its frozen thrust (STUCK).

    ``max_thrusts`` (n,) N nominal; ``health`` (n,) codes; ``factors`` (n,) weak factors;
    ``frozen_thrusts`` (n,) N, the thrust of stuck modules (ignored elsewhere).
    """
    nominal = np.asarray(max_thrusts, dtype=np.float64)
    codes = np.asarray(health)
    available = nominal.copy()
    weak = codes == Health.WEAK
    available[weak] = np.asarray(factors, dtype=np.float64)[weak] * nominal[weak]
    available[codes == Health.DEAD] = 0.0
    stuck = codes == Health.STUCK
    available[stuck] = np.asarray(frozen_thrusts, dtype=np.float64)[stuck]
    return available


__all__ = [
    "FAULT_KINDS",
    "FaultError",
    "ModuleFault",
    "available_max_thrusts",
    "flight_time_of",
    "parse_fault",
    "parse_faults",
]
