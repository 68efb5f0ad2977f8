"""Fault-tolerant allocation: allocate over the modules that are still usable.

What the controller knows of each module is a :class:`ModuleAvailability` (built from
``/module_states`` by the node, or given directly in the ROS-free runner). The rule:

* DEAD (health 3) or an available max thrust <= :data:`DEAD_THRUST`: its column of W is removed;
* WEAK (health 1): its limit is the available max thrust;
* STUCK (health 2): it is removed from the allocation and its frozen force F_i (forward kinematics
  of its applied tilt, twist, thrust) is subtracted, u' = u - W_i F_i, before the others are
  allocated -- so W F = u holds with the stuck module's push included.

The allocation method (an :class:`~.allocation.Allocator` from the table of :mod:`.allocators`)
runs on the usable modules; its instance (W, pinv(W) of the usable modules) is rebuilt only when
the usable set changes.
Failure ends (:class:`FaultStatus`):

* the usable modules are over-actuated but cannot produce the wrench (e.g. the weight) within their
  limits: the lexicographic reachable wrench of :mod:`.priority` -- weight support along world
  z, the torque and the horizontal force in the order of ``priority`` -- with the status of the
  first level that was cut (``weight_not_carried``, ``torque_limited``, ``lateral_limited``);
* the usable modules are collinear (rank W < 6, :class:`UnderActuatedFault`): no torque about
  their line exists, and with the mass centre off that line any thrust rolls the structure (no
  level hover exists). The safe action is a thrust cut on the usable modules (angles held): the
  structure falls level, without the roll-over and lateral fly-away a partial thrust would start,
  and lands under where it was. Commands stay finite; the status says ``under_actuated``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import enum
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import module_forces
from modquad_common.health import Health

from .allocation import (
    AllocationError,
    AllocationResult,
    AllocationStatus,
    Allocator,
    UnderActuatedError,
    ZERO_WRENCH,
)
from .allocators import allocator_class, DEFAULT_ALLOCATION
from .priority import DEFAULT_PRIORITY, Priority
from .reachability import largest_reachable_fraction, ReachableFraction

FloatArray = npt.NDArray[np.float64]

#: N; a module that can give no more than this is treated as dead.
DEAD_THRUST = 1e-6
_ONES3 = np.ones(3)  # (n, 3) squares @ ones: the squared norms (faster than a sum over axis 1)
_ONES3.setflags(write=False)


class UnderActuatedFault(UnderActuatedError):
    """The usable modules are collinear after a fault: the structure is under-actuated."""


class FaultStatus(enum.Enum):
    """What the user reads on the controller's status: ``ok`` (the wrench exactly), the first
    level of the priority order (:mod:`.priority`) that had to be cut -- ``weight_not_carried``
    (the force along world z), ``torque_limited`` (the torque), ``lateral_limited`` (the
    horizontal force; weight support and torque exact) -- or ``under_actuated``.
    """

    OK = "ok"
    LATERAL_LIMITED = "lateral_limited"
    WEIGHT_NOT_CARRIED = "weight_not_carried"
    TORQUE_LIMITED = "torque_limited"
    UNDER_ACTUATED = "under_actuated"


_STATUS_OF = {
    AllocationStatus.EXACT: FaultStatus.OK,
    AllocationStatus.LATERAL_LIMITED: FaultStatus.LATERAL_LIMITED,
    AllocationStatus.WEIGHT_LIMITED: FaultStatus.WEIGHT_NOT_CARRIED,
    AllocationStatus.TORQUE_LIMITED: FaultStatus.TORQUE_LIMITED,
}


@dataclass(frozen=True, eq=False)
class ModuleAvailability:
    """What each module can do now.

    Attributes
    ----------
    available_max_thrust : (n,) N (0 dead, factor * max weak).
    health : (n,) int :class:`~modquad_common.health.Health` codes.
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
        if np.any((health < Health.HEALTHY) | (health > Health.DEAD)):
            raise AllocationError(f"health codes must be in 0..3, got {health.tolist()}")
        usable = (health != Health.DEAD) & (health != Health.STUCK) & (limits > DEAD_THRUST)
        for name, value in (
            ("available_max_thrust", limits),
            ("health", health),
            ("stuck_forces", stuck),
            ("_usable", usable),
            ("_stuck", health == Health.STUCK),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "all_usable", bool(np.all(usable)))

    @classmethod
    def healthy(cls, max_thrusts: npt.ArrayLike) -> ModuleAvailability:
        """Every module healthy at its max thrust (n,) N."""
        limits = np.asarray(max_thrusts, dtype=np.float64)
        return cls(
            limits, np.zeros(limits.shape[0], dtype=np.int64), np.zeros((limits.shape[0], 3))
        )

    @classmethod
    def from_states(
        cls, available_max_thrust: npt.ArrayLike, health: npt.ArrayLike, actuators: npt.ArrayLike
    ) -> ModuleAvailability:
        """From a /module_states sample: available thrusts (n,), health (n,), applied actuator
        states (n, 3) (tilt rad, twist rad, thrust N) -- a stuck module's frozen force is their
        forward kinematics.
        """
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

    def matches(
        self, available_max_thrust: npt.ArrayLike, health: npt.ArrayLike, actuators: npt.ArrayLike
    ) -> bool:
        """Whether a /module_states sample (the arguments of :meth:`from_states`) gives this
        availability again: same available thrusts, same health and, for a STUCK module only,
        the same frozen force (a healthy module's actuator state does not matter).
        """
        limits = np.asarray(available_max_thrust, dtype=np.float64)
        codes = np.asarray(health)
        if not (
            np.array_equal(limits, self.available_max_thrust)
            and np.array_equal(codes, self.health)
        ):
            return False
        if not self._stuck.any():
            return True
        states = np.asarray(actuators, dtype=np.float64)
        if states.shape != (self.n, 3):
            return False
        stuck_forces = module_forces(states[self._stuck])
        return bool(np.array_equal(stuck_forces, self.stuck_forces[self._stuck]))

    def describe(self, module_ids: Sequence[str] | None = None) -> str:
        """``"healthy"`` or e.g. ``"module m3 dead, module m5 weak (2.1 N)"``: modules named by
        ``module_ids`` (n,), else by 1-based index.
        """
        names = {Health.WEAK: "weak", Health.STUCK: "stuck", Health.DEAD: "dead"}
        parts = []
        for i, code in enumerate(self.health.tolist()):
            name = module_ids[i] if module_ids is not None else str(i + 1)
            if code == Health.WEAK:
                parts.append(f"module {name} weak ({self.available_max_thrust[i]:.3g} N)")
            elif code in names:
                parts.append(f"module {name} {names[code]}")
        return ", ".join(parts) if parts else "healthy"


def updated_availability(
    current: ModuleAvailability | None,
    available_max_thrust: npt.ArrayLike,
    health: npt.ArrayLike,
    actuators: npt.ArrayLike,
) -> ModuleAvailability:
    """The availability of a /module_states sample: ``current`` itself when the sample
    :meth:`~ModuleAvailability.matches` it (so the allocator's per-availability preparation is
    not redone every cycle), else a new one (:meth:`ModuleAvailability.from_states`, which
    raises AllocationError on a bad sample).
    """
    if current is not None and current.matches(available_max_thrust, health, actuators):
        return current
    return ModuleAvailability.from_states(available_max_thrust, health, actuators)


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
    result : the allocation method's :class:`~.allocation.AllocationResult` on the usable
        modules (None on the fast path, where pinv(W) u kept every limit, or under-actuated).
    """

    forces: FloatArray
    wrench: FloatArray
    error: FloatArray
    status: FaultStatus
    usable: npt.NDArray[np.bool_]
    result: AllocationResult | None = None

    @classmethod
    def _of(
        cls,
        forces: FloatArray,
        wrench: FloatArray,
        error: FloatArray,
        status: FaultStatus,
        usable: npt.NDArray[np.bool_],
        result: AllocationResult | None = None,
    ) -> FaultAllocation:
        """The same record built without the frozen-dataclass ``__init__`` (a third of its cost;
        the per-cycle path, whose fields are the allocator's own arrays).
        """
        record = object.__new__(cls)
        record.__dict__.update(
            forces=forces,
            wrench=wrench,
            error=error,
            status=status,
            usable=usable,
            result=result,
        )
        return record


@dataclass
class FaultTolerantAllocator:
    """Allocation over the usable modules of a structure (module docstring), with memory: the
    method's instance on the current usable set and its warm start.

    ``positions`` (n, 3) m, structure frame; ``max_thrusts`` (n,) N; ``method`` a name of
    :data:`~.allocators.ALLOCATORS`; ``priority`` what a bounded method keeps first of a demand
    out of reach (:class:`~.priority.Priority`).
    """

    positions: FloatArray
    max_thrusts: FloatArray
    method: str = DEFAULT_ALLOCATION
    priority: Priority = DEFAULT_PRIORITY
    _usable_key: bytes | None = field(default=None, init=False, repr=False)
    _sub: Allocator | None = field(default=None, init=False, repr=False)
    _under_actuated: str | None = field(default=None, init=False, repr=False)
    _warm: FloatArray | None = field(default=None, init=False, repr=False)
    _previous: AllocationResult | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self._method = allocator_class(self.method)
        if not isinstance(self.priority, Priority):
            raise AllocationError(f"priority must be a Priority, got {self.priority!r}")
        self.positions = np.asarray(self.positions, dtype=np.float64)
        self.max_thrusts = np.asarray(self.max_thrusts, dtype=np.float64)
        full = self._build(self.positions)  # raises for a collinear structure
        self._matrix_full = full.matrix
        self._bounded = full.bounded
        if self.max_thrusts.shape != (self.n,) or not (
            np.isfinite(self.max_thrusts).all() and (self.max_thrusts >= 0).all()
        ):
            raise AllocationError(
                f"max_thrusts must be {self.n} finite thrusts >= 0 N, got {self.max_thrusts!r}"
            )
        self._healthy = ModuleAvailability.healthy(self.max_thrusts)
        # what the per-cycle path needs of the current availability, rebuilt when it changes
        self._prepared_for: ModuleAvailability | None = None
        self._fast: FloatArray | None = None  # pinv(W) when every module is usable
        self._limits = self.max_thrusts
        self._limits_squared = self.max_thrusts**2

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.positions.shape[0]

    def _build(self, positions: FloatArray) -> Allocator:
        """The method's instance on ``positions`` (a bounded method with the priority)."""
        if self._method.bounded:  # type: ignore[attr-defined]
            return self._method(positions, priority=self.priority)
        return self._method(positions)

    @property
    def under_actuated_reason(self) -> str | None:
        """The under-actuation error of the current usable set (None when over-actuated)."""
        return self._under_actuated

    def _select(self, usable: npt.NDArray[np.bool_]) -> None:
        key = usable.tobytes()
        if key == self._usable_key:
            return
        self._usable_key, self._warm, self._sub, self._under_actuated = key, None, None, None
        self._previous = None
        try:
            if not np.any(usable):
                raise UnderActuatedFault("no usable module is left")
            self._sub = self._build(self.positions[usable])
        except UnderActuatedError as error:
            self._under_actuated = str(UnderActuatedFault(f"after the faults, {error}"))

    def _prepare(self, availability: ModuleAvailability) -> None:
        """Checks and per-availability arrays, once per availability (not every cycle): the size,
        the usable set's sub-allocator, the limits and their squares.
        """
        if availability.n != self.n:
            raise AllocationError(
                f"availability is for {availability.n} modules, the structure has {self.n}"
            )
        self._select(availability.usable)
        self._limits = np.minimum(self.max_thrusts, availability.available_max_thrust)
        self._limits_squared = self._limits**2
        self._fast = None
        if availability.all_usable and self._sub is not None:
            self._fast = self._sub.pseudo_inverse
        self._prepared_for = availability

    def allocate(
        self,
        wrench: npt.ArrayLike,
        availability: ModuleAvailability | None = None,
        up: npt.ArrayLike | None = None,
    ) -> FaultAllocation:
        """Forces of every module for ``wrench`` (6,) [N; N m], structure frame; ``up`` (3,)
        the world vertical in the structure frame, R^T e_z, which the priority of a demand out
        of reach ranks the weight support along (None: structure z).
        """
        u = np.asarray(wrench, dtype=np.float64)
        if u.shape != (6,):
            raise AllocationError(f"a wrench must be 6 finite numbers, got shape {u.shape}")
        if availability is None:
            availability = self._healthy
        if availability is not self._prepared_for:
            self._prepare(availability)
        pseudo_inverse = self._fast
        if pseudo_inverse is not None:
            # every module usable (the common case): pinv(W) u, exact for a full-rank W
            forces = pseudo_inverse.dot(u).reshape(self.n, 3)
            if not self._bounded:
                # a sum is non-finite when an entry is (and, rarely, when it overflows)
                if not math.isfinite(u.sum()):
                    _check_finite(u)
                return FaultAllocation._of(forces, u, ZERO_WRENCH, FaultStatus.OK, self._usable)
            # no limit binds: the unbounded cost plus one check (a non-finite u fails it and is
            # rejected below)
            if (((forces * forces) @ _ONES3) <= self._limits_squared).all():
                return FaultAllocation._of(forces, u, ZERO_WRENCH, FaultStatus.OK, self._usable)
        _check_finite(u)
        if pseudo_inverse is not None:
            return self._allocate_all(u, availability, up)
        usable, stuck = availability.usable, availability.stuck
        forces = np.zeros((self.n, 3))
        forces[stuck] = availability.stuck_forces[stuck]
        stuck_wrench = self._matrix_full @ forces.ravel()
        target = u - stuck_wrench
        result = None
        if self._sub is None:
            status = FaultStatus.UNDER_ACTUATED  # safe action: thrust cut on the usable modules
        else:
            result = self._solve(target, self._limits[usable], up)
            forces[usable] = result.forces
            status = _STATUS_OF[result.status]
        allocated = self._matrix_full @ forces.ravel()
        return FaultAllocation(forces, allocated, u - allocated, status, usable, result)

    @property
    def _usable(self) -> npt.NDArray[np.bool_]:
        assert self._prepared_for is not None
        return self._prepared_for.usable

    def _solve(
        self, target: FloatArray, limits: FloatArray, up: npt.ArrayLike | None
    ) -> AllocationResult:
        """The method on the usable modules, warm-started from its last solves: the last exact
        dual multiplier, and the last lexicographic result (its stages' multipliers).
        """
        assert self._sub is not None
        result = self._sub.allocate(target, limits, self._warm, up, self._previous)
        if result.levels:
            self._previous = result
        elif result.iterations:
            self._warm = result.multiplier
        return result

    def reachable_fraction(
        self,
        fixed: npt.ArrayLike,
        scaled: npt.ArrayLike,
        availability: ModuleAvailability | None = None,
    ) -> ReachableFraction:
        """The reachability certificate of the line fixed + s scaled (s in [0, 1]; wrenches
        (6,) [N; N m], structure frame) for the current availability: the largest reachable s,
        bracketed (lower end solved exactly, upper end certified by the support function;
        :func:`.reachability.largest_reachable_fraction`). A stuck module's frozen push counts
        as given. Raises :class:`UnderActuatedFault` when the usable modules are collinear.
        """
        if availability is None:
            availability = self._healthy
        if availability is not self._prepared_for:
            self._prepare(availability)
        if self._sub is None:
            raise UnderActuatedFault(self._under_actuated or "no usable module is left")
        base = np.asarray(fixed, dtype=np.float64)
        if availability.stuck.any():
            forces = np.zeros((self.n, 3))
            forces[availability.stuck] = availability.stuck_forces[availability.stuck]
            base = base - self._matrix_full @ forces.ravel()
        return largest_reachable_fraction(
            self._sub.matrix, self._limits[availability.usable], base, scaled
        )

    def _allocate_all(
        self, u: FloatArray, availability: ModuleAvailability, up: npt.ArrayLike | None
    ) -> FaultAllocation:
        """Every module usable and some limit binding: the bounded method's solve."""
        result = self._solve(u, self._limits, up)
        status = _STATUS_OF[result.status]
        return FaultAllocation(
            result.forces, result.wrench, result.error, status, availability.usable, result
        )


def _check_finite(u: FloatArray) -> None:
    if not np.isfinite(u).all():
        raise AllocationError(f"a wrench must be 6 finite numbers, got {u.tolist()}")


__all__ = [
    "DEAD_THRUST",
    "FaultAllocation",
    "FaultStatus",
    "FaultTolerantAllocator",
    "ModuleAvailability",
    "UnderActuatedFault",
    "updated_availability",
]
