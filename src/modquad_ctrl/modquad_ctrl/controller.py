"""Hierarchical controller of a flight structure (paper Sec. III-C/D).

Outer loop, position (world frame): a PD(+I) law with acceleration feed-forward gives the force

    f_w = M (a_ref + Kp e_p + Kd e_v + Ki int e_p + g z),  e_p = p_ref - p, e_v = v_ref - v

which is rotated into the structure frame, f = R^T f_w. An over-actuated structure produces it in
any direction, so the attitude is free to follow its own reference.

Inner loop, attitude (structure frame): the geometric PD law on SO(3) (Lee, Leok, McClamroch
2010) with the gyroscopic and reference feed-forward of the rigid body J_S w' = tau - w x J_S w:

    e_R = 1/2 vee(R_d^T R - R^T R_d),  e_w = w - R^T R_d w_d
    tau = -K_R e_R - K_w e_w + w x J_S w - J_S ([w]x R^T R_d w_d - R^T R_d w_d')

Gains are given as natural frequencies and damping ratios times a gain model (M_g, J_g):
Kp = M_g wp^2, Kd = 2 zeta_p wp M_g, K_R = wa^2 J_g, K_w = 2 zeta_a wa J_g. ``gain_mode``
``scaled`` takes the structure's (M, J_S), so every structure has the same closed-loop poles (per
axis: s^2 + 2 zeta w s + w^2) whatever its mass and inertia; ``fixed`` takes (``nominal_mass``,
diag(``nominal_inertia``)) -- the same K_p, K_d, K_R, K_w for every structure.
``feedforward_model`` picks the (M_f, J_f) of the feed-forward terms M_f (a_ref + g z),
w x J_f w and J_f (...): ``true`` (the structure's), ``nominal`` (the nominal ones) or ``none``
(no a_ref, gyroscopic or reference angular feed-forward; the weight is still compensated, with
the structure's true mass M, since no hover exists without it: M g z is a measured trim, not a
model term). With ``nominal`` the weight is M_nom g z, so without integral action a wrong
nominal mass leaves a steady height error (M - M_nom) g / K_p.

State layout and quaternion order (w, x, y, z) are those of :mod:`modquad_common.body_state`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.geometry import GRAVITY, quaternion_to_rotation, vee
from modquad_common.structure import FlightStructure

from .allocation import AllocationError, inverse_kinematics, MinNormAllocator
from .allocators import DEFAULT_ALLOCATION
from .fault_tolerant import (
    FaultAllocation,
    FaultStatus,
    FaultTolerantAllocator,
    ModuleAvailability,
)
from .priority import DEFAULT_PRIORITY, Priority
from .trajectories import Reference

FloatArray = npt.NDArray[np.float64]


GAIN_MODES = ("scaled", "fixed")
FEEDFORWARD_MODELS = ("true", "nominal", "none")


class GainsError(ModquadError):
    """A controller gain is out of its range."""


@dataclass(frozen=True)
class Gains:
    """Controller gains as closed-loop frequencies (scaled by M and J_S, see the module docstring).

    Attributes
    ----------
    position_frequency : rad/s, wp (default 2: a 1 m step settles in ~3 s, well inside the
        attitude loop).
    position_damping : zeta_p (default 1, critically damped).
    integral_ratio : Ki = M wp^3 * integral_ratio (Routh: < 2 zeta_p for stability of
        s^3 + 2 zeta wp s^2 + wp^2 s + ratio wp^3). Default 0 (PD): the feed-forward M g is exact
        for a known structure and a clamped integral only slowed the settling of a 0.8 m step in
        the runner (5 s error 0.7 mm with PD vs 5 mm with ratio 0.5, limit 0.02); use it
        (e.g. 0.5) against a mass mismatch or a steady disturbance.
    integral_limit : m s, bound of each component of int e_p (anti wind-up, default 0.02).
    attitude_frequency : rad/s, wa (default 6: below the 10 rad/s module angle loop of
        the modules' actuators, which sets the yaw and lateral forces).
    attitude_damping : zeta_a (default 1).
    gain_mode : "scaled" (per-structure M, J_S) | "fixed" (nominal_mass, nominal_inertia).
    nominal_mass : kg, M of the fixed gains and of feedforward_model "nominal".
    nominal_inertia : (3,) principal moments kg m^2 (structure x, y, z) of the same.
    feedforward_model : "true" | "nominal" | "none" (module docstring).
    """

    position_frequency: float = 2.0
    position_damping: float = 1.0
    integral_ratio: float = 0.0
    integral_limit: float = 0.02
    attitude_frequency: float = 6.0
    attitude_damping: float = 1.0
    gain_mode: str = "scaled"
    nominal_mass: float = 1.0
    nominal_inertia: tuple[float, float, float] = (0.05, 0.05, 0.1)
    feedforward_model: str = "true"

    def __post_init__(self) -> None:
        if self.gain_mode not in GAIN_MODES:
            raise GainsError(
                f"gain_mode must be one of {', '.join(GAIN_MODES)}, got {self.gain_mode!r}"
            )
        if self.feedforward_model not in FEEDFORWARD_MODELS:
            raise GainsError(
                f"feedforward_model must be one of {', '.join(FEEDFORWARD_MODELS)}, got "
                f"{self.feedforward_model!r}"
            )
        if not (math.isfinite(self.nominal_mass) and self.nominal_mass > 0):
            raise GainsError(f"nominal_mass must be finite and > 0 kg, got {self.nominal_mass}")
        inertia = tuple(float(v) for v in self.nominal_inertia)
        if len(inertia) != 3 or not all(math.isfinite(v) and v > 0 for v in inertia):
            raise GainsError(
                f"nominal_inertia must be 3 finite moments > 0 kg m^2, got {self.nominal_inertia}"
            )
        object.__setattr__(self, "nominal_inertia", inertia)
        for name in (
            "position_frequency",
            "position_damping",
            "attitude_frequency",
            "attitude_damping",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise GainsError(f"{name} must be finite and > 0, got {value}")
        if not (
            math.isfinite(self.integral_ratio)
            and 0 <= self.integral_ratio < 2 * self.position_damping
        ):
            raise GainsError(
                "integral_ratio must be in [0, 2 position_damping) = "
                f"[0, {2 * self.position_damping:g}), got {self.integral_ratio}"
            )
        if not (math.isfinite(self.integral_limit) and self.integral_limit >= 0):
            raise GainsError(
                f"integral_limit must be finite and >= 0 m s, got {self.integral_limit}"
            )


@dataclass(frozen=True, eq=False)
class ControlParams:
    """What the controller needs of a structure.

    Attributes
    ----------
    mass : M, kg.
    inertia : (3, 3) J_S, kg m^2, structure frame.
    allocator : :class:`MinNormAllocator` of the module positions (raises for collinear
        structures).
    max_thrusts : (n,) N.
    gravity : m/s^2 along world -z.
    """

    mass: float
    inertia: FloatArray
    allocator: MinNormAllocator
    max_thrusts: FloatArray
    gravity: float = GRAVITY

    @classmethod
    def from_structure(cls, structure: FlightStructure, gravity: float = GRAVITY) -> ControlParams:
        """Parameters of a :class:`FlightStructure` (its M, J_S, positions, max thrusts)."""
        return cls(
            structure.total_mass,
            structure.inertia,
            MinNormAllocator.from_structure(structure),
            structure.max_thrusts,
            gravity,
        )

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.allocator.n


def attitude_errors(
    rotation: FloatArray, rates: FloatArray, reference: Reference
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(e_R, e_w, w_d in the body frame) of :func:`compute_wrench`.

    Structure frame, rad, rad/s.
    """
    relative = rotation.T @ reference.rotation  # R^T R_d
    e_r = 0.5 * vee(relative.T - relative)
    w_d = relative @ reference.angular_velocity
    return e_r, rates - w_d, w_d


def compute_wrench(
    state: npt.ArrayLike,
    reference: Reference,
    params: ControlParams,
    gains: Gains,
    integral: npt.ArrayLike | None = None,
) -> FloatArray:
    """Desired body wrench (6,) [force N; torque N m], structure frame, about the mass centre.

    Parameters
    ----------
    state : (13,) body state (position m world, velocity m/s world, quaternion (w, x, y, z)
        structure -> world, body rates rad/s).
    reference : setpoint and derivatives (:class:`Reference`).
    params, gains : the structure and the gains.
    integral : (3,) int e_p dt, m s, world frame (None = zeros); see :func:`integrate_error`.
    """
    return wrench_and_rotation(state, reference, params, gains, integral)[0]


def wrench_and_rotation(
    state: npt.ArrayLike,
    reference: Reference,
    params: ControlParams,
    gains: Gains,
    integral: npt.ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """(:func:`compute_wrench`, R (3, 3) structure -> world of ``state``): the rotation the
    wrench was computed with, whose last row R^T e_z the allocation ranks weight support along.
    """
    s = np.asarray(state, dtype=np.float64)
    rotation = quaternion_to_rotation(s[6:10])
    rates = s[10:13]
    nominal_j = np.diag(gains.nominal_inertia)
    m_gain, j_gain = (
        (params.mass, params.inertia)
        if gains.gain_mode == "scaled"
        else (gains.nominal_mass, nominal_j)
    )
    feedforward = gains.feedforward_model != "none"
    # "none" keeps only the weight, with the true M (the (M_f, J_f) of "none" serve nothing else)
    m_ff, j_ff = {
        "nominal": (gains.nominal_mass, nominal_j),
    }.get(gains.feedforward_model, (params.mass, params.inertia))
    wp, zp = gains.position_frequency, gains.position_damping
    e_p = reference.position - s[0:3]
    e_v = reference.velocity - s[3:6]
    feedback = wp * wp * e_p + 2.0 * zp * wp * e_v
    if integral is not None:
        feedback = feedback + gains.integral_ratio * wp**3 * np.asarray(integral, dtype=np.float64)
    gravity = np.array([0.0, 0.0, params.gravity])
    force_world = m_gain * feedback + m_ff * (
        (reference.acceleration if feedforward else 0.0) + gravity
    )
    wa, za = gains.attitude_frequency, gains.attitude_damping
    e_r, e_w, w_d = attitude_errors(rotation, rates, reference)
    torque = j_gain @ (-wa * wa * e_r - 2.0 * za * wa * e_w)
    if feedforward:
        relative = rotation.T @ reference.rotation
        feed = np.cross(rates, w_d) - relative @ reference.angular_acceleration
        torque = torque + np.cross(rates, j_ff @ rates) - j_ff @ feed
    return np.concatenate([rotation.T @ force_world, torque]), rotation


def integrate_error(
    integral: npt.ArrayLike, state: npt.ArrayLike, reference: Reference, dt: float, gains: Gains
) -> FloatArray:
    """Int e_p after one more period ``dt`` s (world frame, m s), each component clipped to
    +-``gains.integral_limit`` (anti wind-up).
    """
    e_p = reference.position - np.asarray(state, dtype=np.float64)[0:3]
    limit = gains.integral_limit
    return np.clip(np.asarray(integral, dtype=np.float64) + dt * e_p, -limit, limit)


@dataclass(frozen=True, eq=False)
class ControlOutput:
    """One controller answer.

    Attributes
    ----------
    wrench : (6,) desired [force N; torque N m], structure frame.
    forces : (n, 3) module forces N, structure frame (allocated; a stuck module's frozen force).
    command : (n, 3) module commands (tilt rad, twist rad, thrust N).
    allocation : the fault-tolerant allocation (allocated wrench, error, status).
    """

    wrench: FloatArray
    forces: FloatArray
    command: FloatArray
    allocation: FaultAllocation | None = None

    @property
    def status(self) -> FaultStatus:
        """The allocation status (OK without an allocation record)."""
        return FaultStatus.OK if self.allocation is None else self.allocation.status


@dataclass
class Controller:
    """The controller with its memory: the position-error integral, the last command (whose
    angles a zero-thrust module keeps), the module availability and the allocator (with its
    warm start). ``step`` is the per-period entry point.

    ``allocation``: a method of :data:`.allocators.ALLOCATORS`, "thrust_limited" (default) or
    "min_norm", run by the fault-tolerant wrapper (:mod:`.fault_tolerant`); ``priority``: what a
    bounded method keeps first of a demand out of reach (:class:`.priority.Priority`: weight
    support along world z -- the allocator is given R^T e_z each step -- or the torque, and the
    margin). The integral is not advanced while the allocation could not give the demanded
    wrench (anti wind-up).
    """

    params: ControlParams
    gains: Gains = field(default_factory=Gains)
    integral: FloatArray = field(default_factory=lambda: np.zeros(3))
    last_command: FloatArray | None = None
    allocation: str = DEFAULT_ALLOCATION
    availability: ModuleAvailability | None = None
    last_good_state: FloatArray | None = None
    priority: Priority = DEFAULT_PRIORITY
    allocator: FaultTolerantAllocator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.allocator = FaultTolerantAllocator(
            self.params.allocator.positions,
            self.params.max_thrusts,
            self.allocation,
            self.priority,
        )

    def reset(self) -> None:
        """Forget the integral, the last command and the last good state."""
        self.integral = np.zeros(3)
        self.last_command = None
        self.last_good_state = None

    def set_availability(self, availability: ModuleAvailability | None) -> None:
        """Module faults from now on (None: all healthy); re-allocation is from the next step."""
        if availability is not None and availability.n != self.params.n:
            raise AllocationError(
                f"availability is for {availability.n} modules, the structure has {self.params.n}"
            )
        self.availability = availability

    def step(self, state: npt.ArrayLike, reference: Reference, dt: float) -> ControlOutput:
        """The command for ``state`` (13,) against ``reference``; then integrate e_p over ``dt`` s
        (the time until the next call). A non-finite state gets :meth:`hover` (failsafe).
        """
        if not np.all(np.isfinite(np.asarray(state, dtype=np.float64))):
            return self.hover()
        wrench, rotation = wrench_and_rotation(
            state, reference, self.params, self.gains, self.integral
        )
        allocation = self.allocator.allocate(wrench, self.availability, rotation[2])  # R^T e_z
        command = inverse_kinematics(allocation.forces, self.last_command)
        if self.gains.integral_ratio > 0 and allocation.status is FaultStatus.OK:
            self.integral = integrate_error(self.integral, state, reference, dt, self.gains)
        self.last_command = command
        self.last_good_state = np.array(state, dtype=np.float64)
        return ControlOutput(wrench, allocation.forces, command, allocation)

    def hover(self) -> ControlOutput:
        """Failsafe command (stale or non-finite state): the hover wrench of the last good
        attitude, [R^T (0, 0, M g); 0] (level when no state was good yet), allocated as usual.
        The integral and the last good state are left as they are.
        """
        quaternion = (
            np.array([1.0, 0.0, 0.0, 0.0])
            if self.last_good_state is None
            else self.last_good_state[6:10]
        )
        rotation = quaternion_to_rotation(quaternion)
        weight = np.array([0.0, 0.0, self.params.mass * self.params.gravity])
        wrench = np.concatenate([rotation.T @ weight, np.zeros(3)])
        allocation = self.allocator.allocate(wrench, self.availability, rotation[2])
        command = inverse_kinematics(allocation.forces, self.last_command)
        self.last_command = command
        return ControlOutput(wrench, allocation.forces, command, allocation)


__all__ = [
    "ControlOutput",
    "ControlParams",
    "Controller",
    "FEEDFORWARD_MODELS",
    "GAIN_MODES",
    "Gains",
    "GainsError",
    "attitude_errors",
    "compute_wrench",
    "wrench_and_rotation",
    "integrate_error",
]
