"""Fault-tolerant allocation: allocate over the modules that are still usable.

What the controller knows of each module is a :class:`ModuleAvailability` (built from
``/module_states`` by the node, or given directly in the ROS-free runner). The rule:

* DEAD (health 3) or an available max thrust <= :data:`DEAD_THRUST`: its column of W is removed;
* WEAK (health 1): its limit is the available max thrust;
* STUCK (health 2): it is removed from the allocation and its frozen force F_i (forward kinematics
  of its applied tilt, twist, thrust) is subtracted, u' = u - W_i F_i, before the others are
  allocated -- so W F = u holds with the stuck module's push included.

The sub-allocator (W, pinv(W) of the usable modules) is rebuilt only when the usable set changes.
Failure ends (:class:`FaultStatus`):

* the usable modules are over-actuated but cannot produce the wrench (e.g. the weight) within their
  limits: the prioritised closest reachable wrench of :mod:`.limited` -- torque, then vertical
  force, then lateral force -- so the attitude is kept and the structure descends level
  (``weight_not_carried`` when the vertical force had to be cut);
* the usable modules are collinear (rank W < 6, :class:`UnderActuatedFault`): no torque about
  their line exists, and with the mass centre off that line any thrust rolls the structure (no
  level hover exists). The safe action is a thrust cut on the usable modules (angles held): the
  structure falls level, without the roll-over and lateral fly-away a partial thrust would start,
  and lands under where it was. Commands stay finite; the status says ``under_actuated``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import module_forces

from .allocation import AllocationError, Allocator, UnderActuatedError
from .limited import AllocationStatus, LimitedResult

FloatArray = npt.NDArray[np.float64]

HEALTHY, WEAK, STUCK, DEAD = 0, 1, 2, 3
#: N; a module that can give no more than this is treated as dead.
DEAD_THRUST = 1e-6
ALLOCATION_MODES = ("min_norm", "thrust_limited")
_ZERO_WRENCH = np.zeros(6)
_ZERO_WRENCH.setflags(write=False)


class UnderActuatedFault(UnderActuatedError):
    """The usable modules are collinear after a fault: the structure is under-actuated."""


class FaultStatus(enum.Enum):
    """What the user reads on the controller's status."""

    OK = "ok"
    LATERAL_LIMITED = "lateral_limited"
    WEIGHT_NOT_CARRIED = "weight_not_carried"
    TORQUE_LIMITED = "torque_limited"
    UNDER_ACTUATED = "under_actuated"


_STATUS_OF = {
    AllocationStatus.EXACT: FaultStatus.OK,
    AllocationStatus.LATERAL_LIMITED: FaultStatus.LATERAL_LIMITED,
    AllocationStatus.VERTICAL_LIMITED: FaultStatus.WEIGHT_NOT_CARRIED,
    AllocationStatus.TORQUE_LIMITED: FaultStatus.TORQUE_LIMITED,
}


@dataclass(frozen=True, eq=False)
class ModuleAvailability:
    """What each module can do now.

    Attributes
    ----------
    available_max_thrust : (n,) N (0 dead, factor * max weak).
    health : (n,) int codes HEALTHY / WEAK / STUCK / DEAD.
    stuck_forces : (n, 3) N, structure frame, frozen force of each STUCK module (others ignored).
    """

    available_max_thrust: FloatArray
    health: npt.NDArray[np.int64]
    stuck_forces: FloatArray
    # derived in __post_init__ (read-only arrays)
    _usable: npt.NDArray[np.bool_] = field(init=False, repr=False)
    _stuck: npt.NDArray[np.bool_] = field(init=False, repr=False)
    all_usable: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        limits = np.array(self.available_max_thrust, dtype=np.float64)
        health = np.array(self.health, dtype=np.int64)
        stuck = np.array(self.stuck_forces, dtype=np.float64)
        n = limits.shape[0] if limits.ndim == 1 else -1
        if n < 1 or health.shape != (n,) or stuck.shape != (n, 3):
            raise AllocationError(
                f"availability needs (n,) thrusts, (n,) health and (n, 3) stuck forces, got "
                f"{limits.shape}, {health.shape}, {stuck.shape}"
            )
        if not (
            np.all(np.isfinite(limits)) and np.all(limits >= 0) and np.all(np.isfinite(stuck))
        ):
            raise AllocationError(
                "available max thrusts must be finite and >= 0 N, stuck forces finite"
            )
        if np.any((health < HEALTHY) | (health > DEAD)):
            raise AllocationError(f"health codes must be in 0..3, got {health.tolist()}")
        usable = (health != DEAD) & (health != STUCK) & (limits > DEAD_THRUST)
        for name, value in (
            ("available_max_thrust", limits),
            ("health", health),
            ("stuck_forces", stuck),
            ("_usable", usable),
            ("_stuck", health == STUCK),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "all_usable", bool(np.all(usable)))

    @classmethod
    def healthy(cls, max_thrusts: npt.ArrayLike) -> "ModuleAvailability":
        """Every module healthy at its max thrust (n,) N."""
        limits = np.asarray(max_thrusts, dtype=np.float64)
        return cls(
            limits, np.zeros(limits.shape[0], dtype=np.int64), np.zeros((limits.shape[0], 3))
        )

    @classmethod
    def from_states(
        cls, available_max_thrust: npt.ArrayLike, health: npt.ArrayLike, actuators: npt.ArrayLike
    ) -> "ModuleAvailability":
        """From a /module_states sample: available thrusts (n,), health (n,), applied actuator
        states (n, 3) (tilt rad, twist rad, thrust N) -- a stuck module's frozen force is their
        forward kinematics."""
        return cls(
            np.asarray(available_max_thrust, dtype=np.float64),
            np.asarray(health, dtype=np.int64),
            module_forces(actuators),
        )

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.available_max_thrust.shape[0]

    @property
    def usable(self) -> npt.NDArray[np.bool_]:
        """(n,) modules the allocation uses (not dead, not stuck, some thrust left)."""
        return self._usable

    @property
    def stuck(self) -> npt.NDArray[np.bool_]:
        """(n,) STUCK modules."""
        return self._stuck

    def describe(self) -> str:
        """``"healthy"`` or e.g. ``"module 3 dead, module 5 weak (2.1 N)"`` (1-based)."""
        names = {WEAK: "weak", STUCK: "stuck", DEAD: "dead"}
        parts = []
        for i, code in enumerate(self.health.tolist()):
            if code == WEAK:
                parts.append(f"module {i + 1} weak ({self.available_max_thrust[i]:.3g} N)")
            elif code in names:
                parts.append(f"module {i + 1} {names[code]}")
        return ", ".join(parts) if parts else "healthy"


@dataclass(frozen=True, eq=False)
class FaultAllocation:
    """One fault-tolerant allocation.

    Attributes
    ----------
    forces : (n, 3) N, structure frame, every module (dead: 0; stuck: its frozen force).
    wrench : (6,) allocated wrench, stuck modules included.
    error : (6,) demanded minus allocated wrench.
    status : :class:`FaultStatus`.
    usable : (n,) modules the allocation drove.
    limited : the sub-problem's :class:`LimitedResult` (None for min_norm or under-actuated).
    """

    forces: FloatArray
    wrench: FloatArray
    error: FloatArray
    status: FaultStatus
    usable: npt.NDArray[np.bool_]
    limited: LimitedResult | None = None


@dataclass
class FaultTolerantAllocator:
    """Allocation over the usable modules of a structure (module docstring), with memory: the
    sub-allocator of the current usable set and the warm start of the thrust-limited solver.

    ``positions`` (n, 3) m, structure frame; ``max_thrusts`` (n,) N; ``mode`` one of
    :data:`ALLOCATION_MODES`.
    """

    positions: FloatArray
    max_thrusts: FloatArray
    mode: str = "thrust_limited"
    _usable_key: bytes | None = field(default=None, init=False, repr=False)
    _sub: Allocator | None = field(default=None, init=False, repr=False)
    _under_actuated: str | None = field(default=None, init=False, repr=False)
    _warm: FloatArray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.mode not in ALLOCATION_MODES:
            raise AllocationError(
                f"allocation must be one of {', '.join(ALLOCATION_MODES)}, got {self.mode!r}"
            )
        self.positions = np.asarray(self.positions, dtype=np.float64)
        self.max_thrusts = np.asarray(self.max_thrusts, dtype=np.float64)
        self._matrix_full = Allocator(self.positions).matrix  # raises for a collinear structure
        self._healthy = ModuleAvailability.healthy(self.max_thrusts)
        self._limits_of: ModuleAvailability | None = None
        self._limits = self.max_thrusts
        self._limits_squared = self.max_thrusts**2

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.positions.shape[0]

    @property
    def under_actuated_reason(self) -> str | None:
        """The under-actuation error of the current usable set (None when over-actuated)."""
        return self._under_actuated

    def _select(self, usable: npt.NDArray[np.bool_]) -> None:
        key = usable.tobytes()
        if key == self._usable_key:
            return
        self._usable_key, self._warm, self._sub, self._under_actuated = key, None, None, None
        try:
            if not np.any(usable):
                raise UnderActuatedFault("no usable module is left")
            self._sub = Allocator(self.positions[usable])
        except UnderActuatedError as error:
            self._under_actuated = str(UnderActuatedFault(f"after the faults, {error}"))

    def allocate(
        self, wrench: npt.ArrayLike, availability: ModuleAvailability | None = None
    ) -> FaultAllocation:
        """Forces of every module for ``wrench`` (6,) [N; N m], structure frame."""
        u = np.asarray(wrench, dtype=np.float64)
        if u.shape != (6,) or not np.all(np.isfinite(u)):
            raise AllocationError(f"a wrench must be 6 finite numbers, got shape {u.shape}")
        if availability is None:
            availability = self._healthy
        if availability.n != self.n:
            raise AllocationError(
                f"availability is for {availability.n} modules, the structure has {self.n}"
            )
        usable, stuck = availability.usable, availability.stuck
        self._select(usable)
        if availability.all_usable and self._sub is not None:
            return self._allocate_all(u, availability)
        forces = np.zeros((self.n, 3))
        forces[stuck] = availability.stuck_forces[stuck]
        stuck_wrench = self._matrix_full @ forces.ravel()
        target = u - stuck_wrench
        limited = None
        if self._sub is None:
            status = FaultStatus.UNDER_ACTUATED  # safe action: thrust cut on the usable modules
        elif self.mode == "min_norm":
            forces[usable] = self._sub.forces(target)
            status = FaultStatus.OK
        else:
            limits = np.minimum(self.max_thrusts, availability.available_max_thrust)[usable]
            limited = self._sub.limited(target, limits, self._warm)
            if limited.iterations:
                self._warm = limited.multiplier
            forces[usable] = limited.forces
            status = _STATUS_OF[limited.status]
        allocated = self._matrix_full @ forces.ravel()
        return FaultAllocation(forces, allocated, u - allocated, status, usable, limited)

    def _allocate_all(self, u: FloatArray, availability: ModuleAvailability) -> FaultAllocation:
        """Every module usable (the common case): the sub-allocator is the whole structure."""
        assert self._sub is not None
        if self.mode == "min_norm":
            # W pinv(W) = I for a full-rank W: the wrench is exact
            return FaultAllocation(
                self._sub.forces(u), u, _ZERO_WRENCH, FaultStatus.OK, availability.usable
            )
        if availability is not self._limits_of:
            self._limits = np.minimum(self.max_thrusts, availability.available_max_thrust)
            self._limits_squared = self._limits**2
            self._limits_of = availability
        # fast path (no limit binds): pinv(W) u as it is, the old min_norm cost plus one check
        fast = (self._sub.pseudo_inverse @ u).reshape(self.n, 3)
        if np.all(np.einsum("ij,ij->i", fast, fast) <= self._limits_squared):
            return FaultAllocation(fast, u, _ZERO_WRENCH, FaultStatus.OK, availability.usable)
        limited = self._sub.limited(u, self._limits, self._warm)
        if limited.iterations:
            self._warm = limited.multiplier
        status = _STATUS_OF[limited.status]
        return FaultAllocation(
            limited.forces, limited.wrench, limited.error, status, availability.usable, limited
        )


__all__ = [
    "ALLOCATION_MODES",
    "DEAD",
    "DEAD_THRUST",
    "FaultAllocation",
    "FaultStatus",
    "FaultTolerantAllocator",
    "HEALTHY",
    "ModuleAvailability",
    "STUCK",
    "UnderActuatedFault",
    "WEAK",
]
