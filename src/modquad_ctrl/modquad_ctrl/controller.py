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
from modquad_common.limits import quote
from modquad_common.structure import FlightStructure

from .allocation import AllocationError, inverse_kinematics, MinNormAllocator
from .allocators import allocator_class, DEFAULT_ALLOCATION
from .fault_tolerant import (
    FaultAllocation,
    FaultStatus,
    FaultTolerantAllocator,
    ModuleAvailability,
    UnderActuatedFault,
)
from .flight_phases import DescentProfile, FlightPhase, PhaseSettings, PhaseTracker, yaw_of
from .governor import DEFAULT_GOVERNOR_RATE, ReferenceGovernor, scaled_reference
from .priority import DEFAULT_PRIORITY, Priority
from .safe_actions import BlindDescent, LevelHoverAllocation
from .trajectories import Reference

FloatArray = npt.NDArray[np.float64]


GAIN_MODES = ("scaled", "fixed")
#: Default integral_ratio, 4/27: with zeta_p = 1 the closed loop s^3 + 2 wp s^2 + wp^2 s +
#: ratio wp^3 = (s + wp/3)^2 (s + 4 wp/3) -- the largest ratio whose poles are all real (no
#: oscillating integral mode; 0.5 gives a pair at zeta 0.39 that doubled the tracking error of the
#: gentle 6-DoF reference); a disturbance step's error decays as exp(-wp t / 3).
DEFAULT_INTEGRAL_RATIO = 4.0 / 27.0
#: The default integral_limit carries a payload of this fraction of M ...
PAYLOAD_FRACTION = 0.1
#: ... with this margin (a payload off the mass centre, a wind on top of it).
INTEGRAL_MARGIN = 1.5
#: m s: M Ki' limit = INTEGRAL_MARGIN PAYLOAD_FRACTION M g at the default gains (wp = 2 rad/s):
#: 1.5 x 0.1 x 9.81 / (4/27 x 2^3) = 1.24, rounded up.
DEFAULT_INTEGRAL_LIMIT = 1.25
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
        s^3 + 2 zeta wp s^2 + wp^2 s + ratio wp^3). Default :data:`DEFAULT_INTEGRAL_RATIO`
        (4/27, all poles real): a steady wind, a payload or a mass mismatch leaves no steady
        position error.
    integral_limit : m s, bound of each component of int e_p (anti wind-up); the default
        :data:`DEFAULT_INTEGRAL_LIMIT` lets the integral carry a payload of
        :data:`PAYLOAD_FRACTION` of M with the margin :data:`INTEGRAL_MARGIN` at the default
        gains. The integral advances only while the allocation is exact and the structure is
        airborne (:class:`Controller`).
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
    integral_ratio: float = DEFAULT_INTEGRAL_RATIO
    integral_limit: float = DEFAULT_INTEGRAL_LIMIT
    attitude_frequency: float = 6.0
    attitude_damping: float = 1.0
    gain_mode: str = "scaled"
    nominal_mass: float = 1.0
    nominal_inertia: tuple[float, float, float] = (0.05, 0.05, 0.1)
    feedforward_model: str = "true"

    def __post_init__(self) -> None:
        if self.gain_mode not in GAIN_MODES:
            raise GainsError(
                f"gain_mode must be one of {', '.join(GAIN_MODES)}, got {quote(self.gain_mode)}"
            )
        if self.feedforward_model not in FEEDFORWARD_MODELS:
            raise GainsError(
                f"feedforward_model must be one of {', '.join(FEEDFORWARD_MODELS)}, got "
                f"{quote(self.feedforward_model)}"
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
        feed = _cross(rates, w_d) - relative @ reference.angular_acceleration
        torque = torque + _cross(rates, j_ff @ rates) - j_ff @ feed
    return np.concatenate([rotation.T @ force_world, torque]), rotation


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """The cross product a x b of two 3-vectors (np.cross costs ~10 times more here)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def integrate_error(
    integral: npt.ArrayLike, state: npt.ArrayLike, reference: Reference, dt: float, gains: Gains
) -> FloatArray:
    """Int e_p after one more period ``dt`` s (world frame, m s), each component clipped to
    +-``gains.integral_limit`` (anti wind-up).
    """
    e_p = reference.position - np.asarray(state, dtype=np.float64)[0:3]
    limit = gains.integral_limit
    return np.clip(np.asarray(integral, dtype=np.float64) + dt * e_p, -limit, limit)


def integral_force(params: ControlParams, gains: Gains, integral: npt.ArrayLike) -> FloatArray:
    """The integral action's force (3,) N, world: M_g Ki' int e_p (the term of
    :func:`compute_wrench`; a payload's weight or a steady wind once it has converged).
    """
    m_gain = params.mass if gains.gain_mode == "scaled" else gains.nominal_mass
    rate = gains.integral_ratio * gains.position_frequency**3
    return (m_gain * rate) * np.asarray(integral, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class ControlOutput:
    """One controller answer.

    Attributes
    ----------
    wrench : (6,) desired [force N; torque N m], structure frame.
    forces : (n, 3) module forces N, structure frame (allocated; a stuck module's frozen force).
    command : (n, 3) module commands (tilt rad, twist rad, thrust N).
    allocation : the fault-tolerant allocation (allocated wrench, error, status).
    phase : the flight phase of this period (:mod:`.flight_phases`; None: a bare hover).
    reference : the reference flown: the given one scaled by ``reference_scale`` towards the
        base attitude (:func:`.governor.scaled_reference`), on the landing profile while
        landing (None for the failsafes).
    reference_scale : the flown share of the reference's attitude excursion (and its rates), the
        phase blend b times the governor's attitude factor g (:mod:`.governor`).
    governor_scale : min(g, sigma) in [0, 1]: how much the governor slowed the reference this
        period (1: not limiting; always 1 without a governor).
    feedforward_scale : sigma in [0, 1], the certified share of the acceleration feed-forward
        flown this period.
    safe_action : what the controller does instead of tracking (:data:`SAFE_LEVEL_DESCENT`,
        :data:`SAFE_THRUST_CUT`, :data:`SAFE_LARGEST_LIFT`, :data:`SAFE_BLIND_DESCENT`), or None.
    """

    wrench: FloatArray
    forces: FloatArray
    command: FloatArray
    allocation: FaultAllocation | None = None
    phase: FlightPhase | None = None
    reference: Reference | None = None
    reference_scale: float = 1.0
    governor_scale: float = 1.0
    feedforward_scale: float = 1.0
    safe_action: str | None = None

    @property
    def status(self) -> FaultStatus:
        """The allocation status (OK without an allocation record)."""
        return FaultStatus.OK if self.allocation is None else self.allocation.status


@dataclass
class Controller:
    """The controller with its memory: the position-error integral, the last command (whose
    angles a zero-thrust module keeps), the module availability, the allocator (with its warm
    start), the flight phase (:mod:`.flight_phases`) and the reference governor
    (:mod:`.governor`). ``step`` is the per-period entry point, the same for the ROS-free runner
    and the controller node.

    ``allocation``: a method of :data:`.allocators.ALLOCATORS`, "thrust_limited" (default) or
    "min_norm", run by the fault-tolerant wrapper (:mod:`.fault_tolerant`); ``priority``: what a
    bounded method keeps first of a demand out of reach (:class:`.priority.Priority`: weight
    support along world z -- the allocator is given R^T e_z each step -- or the torque, and the
    margin). ``phases``: the phase thresholds and landing speeds. ``governor``: scale the
    reference so that the demanded wrench stays reachable (only with a bounded allocation:
    min_norm ignores the limits by definition, and its simulator clips).

    Integral action (anti wind-up): int e_p advances only while the allocation gave the demanded
    wrench exactly (status ok), the structure has lifted off and is not in ground contact.
    """

    params: ControlParams
    gains: Gains = field(default_factory=Gains)
    integral: FloatArray = field(default_factory=lambda: np.zeros(3))
    last_command: FloatArray | None = None
    allocation: str = DEFAULT_ALLOCATION
    availability: ModuleAvailability | None = None
    last_good_state: FloatArray | None = None
    priority: Priority = DEFAULT_PRIORITY
    phases: PhaseSettings = field(default_factory=PhaseSettings)
    governor: bool = True
    governor_rate: float = DEFAULT_GOVERNOR_RATE
    allocator: FaultTolerantAllocator = field(init=False, repr=False)
    tracker: PhaseTracker = field(init=False, repr=False)
    reference_governor: ReferenceGovernor = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.allocator = FaultTolerantAllocator(
            self.params.allocator.positions,
            self.params.max_thrusts,
            self.allocation,
            self.priority,
        )
        self.tracker = PhaseTracker(self.phases)
        self.reference_governor = ReferenceGovernor(self.governor_rate)
        bounded = bool(getattr(allocator_class(self.allocation), "bounded", False))
        self._governed = self.governor and bounded
        self._lift = 0.0  # N, world z of the last allocated force
        self._torque = np.zeros(3)  # N m, structure frame, of the last allocated wrench
        self._blind: BlindDescent | None = None
        self._level_hover_for: ModuleAvailability | None = None
        self._level_hover: LevelHoverAllocation | None = None
        self._stuck_wrench = np.zeros(6)
        self._fast_for: object = _NOT_PREPARED
        self._fast_limits: FloatArray | None = None  # squared limits when every module is usable

    @property
    def phase(self) -> FlightPhase | None:
        """The flight phase of the last step (None before the first state)."""
        return self.tracker.phase

    @property
    def airborne(self) -> bool:
        """Whether the controller holds the structure up (phase takeoff, flight or landing)."""
        return self.tracker.airborne

    def request_takeoff(self) -> str | None:
        """Ask for a take-off (the ``takeoff`` service); None when accepted, else why not."""
        return self.tracker.request_takeoff()

    def request_land(self) -> str | None:
        """Ask for a landing (the ``land`` service); None when accepted, else why not."""
        return self.tracker.request_land()

    def reset(self) -> None:
        """Forget the integral, the last command, the last good state, the phase and the
        governor's memory (a new flight).
        """
        self.integral = np.zeros(3)
        self.last_command = None
        self.last_good_state = None
        self.tracker = PhaseTracker(self.phases)
        self.reference_governor.reset()
        self._lift, self._blind = 0.0, None
        self._torque = np.zeros(3)

    def set_availability(self, availability: ModuleAvailability | None) -> None:
        """Module faults from now on (None: all healthy); re-allocation is from the next step."""
        if availability is not None and availability.n != self.params.n:
            raise AllocationError(
                f"availability is for {availability.n} modules, the structure has {self.params.n}"
            )
        self.availability = availability

    def step(self, state: npt.ArrayLike, reference: Reference, dt: float) -> ControlOutput:
        """The command for ``state`` (13,) against ``reference``; then integrate e_p over ``dt`` s
        (the time until the next call). A non-finite state gets :meth:`blind` (failsafe).
        """
        s = np.asarray(state, dtype=np.float64)
        if not np.all(np.isfinite(s)):
            return self.blind(dt)
        self._blind = None  # a good state ends the open-loop descent
        tracker = self.tracker
        mass, gravity = self.params.mass, self.params.gravity
        phase = tracker.update(
            s, self._lift, mass * gravity, dt, reference.position, yaw_of(reference.quaternion)
        )
        self.last_good_state = s.copy()
        if phase.idle:
            return self._idle(s, phase)
        descent = tracker.descent if phase is FlightPhase.LANDING else None
        climb = tracker.climb.sample() if tracker.climb is not None else None
        base = tracker.base_quaternion()
        blend = tracker.blend

        def scaled(fraction: float) -> Reference:
            flown = scaled_reference(reference, base, fraction)
            if descent is not None:
                return _on_descent(flown, descent, base)
            return flown if climb is None else _on_climb(flown, climb)

        governor = self.reference_governor
        share = blend * (governor.factor if self._governed else 1.0)
        flown = scaled(share)
        wrench, rotation = wrench_and_rotation(s, flown, self.params, self.gains, self.integral)
        up = rotation[2]  # R^T e_z
        sigma = 1.0
        allocation = None
        if self._governed and share > 0.0 and not self._fast_reachable(wrench):
            allocation = self.allocator.allocate(wrench, self.availability, up)
            if allocation.status is not FaultStatus.OK:  # out of reach: govern
                # feedback (and weight) fixed, the acceleration feed-forward scaled: the wrench
                # is affine in sigma, so the certificate is exact
                unforced = _without_acceleration(flown)
                feedback = compute_wrench(s, unforced, self.params, self.gains, self.integral)
                sigma = self._certified_fraction(feedback, wrench - feedback)
                if sigma < 1.0:
                    wrench = feedback + sigma * (wrench - feedback)
                    flown = _with_acceleration_scaled(flown, sigma)
                    allocation = None
        if self._governed and blend > 0.0:
            governor.advance(sigma, dt)
        if allocation is None:
            allocation = self.allocator.allocate(wrench, self.availability, up)
        safe_action = None
        if allocation.status is FaultStatus.UNDER_ACTUATED:
            allocation, safe_action = self._under_actuated(wrench, allocation)
        elif allocation.status is FaultStatus.WEIGHT_NOT_CARRIED:
            safe_action = SAFE_LARGEST_LIFT
        command = inverse_kinematics(allocation.forces, self.last_command)
        if (
            self.gains.integral_ratio > 0
            and allocation.status is FaultStatus.OK
            and tracker.lifted_off
            and not tracker.in_contact(s)
        ):
            self.integral = integrate_error(self.integral, s, flown, dt, self.gains)
        self.last_command = command
        self._lift = float(rotation[2] @ allocation.wrench[0:3])
        self._torque = np.array(allocation.wrench[3:6], dtype=np.float64)
        return ControlOutput(
            wrench,
            allocation.forces,
            command,
            allocation,
            phase=phase,
            reference=flown,
            reference_scale=share,
            governor_scale=min(governor.factor, sigma) if self._governed else 1.0,
            feedforward_scale=sigma,
            safe_action=safe_action,
        )

    def _fast_reachable(self, wrench: FloatArray) -> bool:
        """Whether pinv(W) ``wrench`` keeps every limit (every module usable; no solve)."""
        availability = self.availability
        if availability is not self._fast_for:
            self._fast_for = availability
            self._fast_limits = None
            if availability is None or availability.all_usable:
                limits = (
                    self.params.max_thrusts
                    if availability is None
                    else np.minimum(self.params.max_thrusts, availability.available_max_thrust)
                )
                self._fast_limits = limits * limits
        if self._fast_limits is None:
            return False
        forces = (self.params.allocator.pseudo_inverse @ wrench).reshape(self.params.n, 3)
        return bool(np.all(np.einsum("ij,ij->i", forces, forces) <= self._fast_limits))

    def _certified_fraction(self, fixed: FloatArray, scaled: FloatArray) -> float:
        """The certified reachable fraction sigma in [0, 1] of the line fixed + sigma scaled
        (0 when ``fixed`` itself is out of reach or the usable modules are collinear).
        """
        try:
            certificate = self.allocator.reachable_fraction(fixed, scaled, self.availability)
        except UnderActuatedFault:
            return 0.0
        return certificate.fraction if certificate.reachable else 0.0

    def _idle(self, state: FloatArray, phase: FlightPhase) -> ControlOutput:
        """Zero thrust, the module angles held (on the ground, no take-off requested)."""
        n = self.params.n
        forces = np.zeros((n, 3))
        command = inverse_kinematics(forces, self.last_command)
        self.last_command, self._lift = command, 0.0
        self._torque = np.zeros(3)
        usable = np.ones(n, dtype=bool) if self.availability is None else self.availability.usable
        allocation = FaultAllocation(
            forces, np.zeros(6), np.zeros(6), FaultStatus.OK, usable, None
        )
        level = scaled_reference(
            _hold(state), self.tracker.base_quaternion(), 0.0
        )  # what the ground attitude is held at
        return ControlOutput(
            np.zeros(6),
            forces,
            command,
            allocation,
            phase=phase,
            reference=level,
            reference_scale=0.0,
            governor_scale=self.reference_governor.factor if self._governed else 1.0,
        )

    def _under_actuated(
        self, wrench: FloatArray, allocation: FaultAllocation
    ) -> tuple[FaultAllocation, str]:
        """The safe action of collinear usable modules (:mod:`.safe_actions`): a level-hover
        allocation and a landing when a level hover exists, else the thrust cut.
        """
        availability = self.availability or ModuleAvailability.healthy(self.params.max_thrusts)
        if availability is not self._level_hover_for:
            self._level_hover_for = availability
            stuck = np.zeros((self.params.n, 3))
            stuck[availability.stuck] = availability.stuck_forces[availability.stuck]
            self._stuck_wrench = self.params.allocator.matrix @ stuck.ravel()
            self._level_hover = LevelHoverAllocation.for_modules(
                self.params.allocator.positions[availability.usable],
                self._stuck_wrench,
                self.params.mass * self.params.gravity,
            )
        hover = self._level_hover
        if hover is None:
            return allocation, SAFE_THRUST_CUT
        usable = availability.usable
        limits = np.minimum(self.params.max_thrusts, availability.available_max_thrust)
        forces = np.zeros((self.params.n, 3))
        forces[availability.stuck] = availability.stuck_forces[availability.stuck]
        forces[usable] = hover.allocate(wrench - self._stuck_wrench, limits[usable])
        allocated = self.params.allocator.matrix @ forces.ravel()
        if self.tracker.phase in (FlightPhase.TAKEOFF, FlightPhase.FLIGHT):
            self.tracker.request_land()
        record = FaultAllocation(
            forces, allocated, wrench - allocated, FaultStatus.UNDER_ACTUATED, usable, None
        )
        return record, SAFE_LEVEL_DESCENT

    def blind(self, elapsed: float) -> ControlOutput:
        """Failsafe command without a usable state (/odom stale or non-finite): the open-loop
        descent of :class:`.safe_actions.BlindDescent` from the last good state (level hover at
        rest when no state was good yet). ``elapsed``: s of the clock since the command in
        force was sent -- the previous failsafe command, or for the first the last tracking
        one (the time since its state): the estimate advances over it, however late this call
        is. The integral and the phase are left as they are; the next :meth:`step` with a good
        state ends it.
        """
        mass, gravity = self.params.mass, self.params.gravity
        trim = integral_force(self.params, self.gains, self.integral)
        if self._blind is None:
            start = self.last_good_state
            if start is None:
                start = np.zeros(13)
                start[2], start[6] = self.phases.ground_height + 1.0, 1.0
                self._blind = BlindDescent.start(start, self.phases)
            else:  # the last tracking command, in force through the silence
                in_force = (self._lift - float(trim[2])) / mass - gravity
                self._blind = BlindDescent.start(start, self.phases, in_force, self._torque)
        if self.tracker.phase is not None and self.tracker.phase.idle:
            wrench = np.zeros(6)
        else:
            wrench = self._blind.wrench(mass, gravity, self.params.inertia, elapsed, trim)
        rotation = quaternion_to_rotation(self._blind.quaternion)
        allocation = self.allocator.allocate(wrench, self.availability, rotation[2])
        command = inverse_kinematics(allocation.forces, self.last_command)
        self.last_command = command
        self._lift = float(rotation[2] @ allocation.wrench[0:3])
        self._torque = np.array(allocation.wrench[3:6], dtype=np.float64)
        # the estimate advances under what was allocated (sent), not what was asked
        self._blind.acceleration = (self._lift - float(trim[2])) / mass - gravity
        self._blind.torque = self._torque.copy()
        return ControlOutput(
            wrench,
            allocation.forces,
            command,
            allocation,
            phase=self.tracker.phase,
            reference_scale=0.0,
            governor_scale=self.reference_governor.factor if self._governed else 1.0,
            safe_action=SAFE_BLIND_DESCENT,
        )


_NOT_PREPARED = object()  # the fast-path check's availability before the first step

#: Safe-action names (ControlOutput.safe_action, the status text, /diagnostics).
SAFE_LEVEL_DESCENT = "level descent"
SAFE_THRUST_CUT = "thrust cut"
SAFE_LARGEST_LIFT = "largest world-z thrust, attitude held"
SAFE_BLIND_DESCENT = "open-loop descent"


def _hold(state: FloatArray) -> Reference:
    """A reference at ``state``'s position at rest (what an idle structure holds)."""
    zero = np.zeros(3)
    return Reference(state[0:3].copy(), zero, zero, state[6:10].copy(), zero, zero)


def _without_acceleration(flown: Reference) -> Reference:
    """``flown`` without its linear and angular acceleration (the feed-forward the governor
    scales).
    """
    zero = np.zeros(3)
    return Reference(
        flown.position,
        flown.velocity,
        zero,
        flown.quaternion,
        flown.angular_velocity,
        zero.copy(),
    )


def _with_acceleration_scaled(flown: Reference, sigma: float) -> Reference:
    """``flown`` with its linear and angular acceleration times ``sigma``."""
    return Reference(
        flown.position,
        flown.velocity,
        sigma * flown.acceleration,
        flown.quaternion,
        flown.angular_velocity,
        sigma * flown.angular_acceleration,
    )


def _on_climb(flown: Reference, climb: tuple[FloatArray, FloatArray, FloatArray]) -> Reference:
    """``flown`` with the take-off climb offset (o, o', o'') added to its position, velocity and
    acceleration (the climb's own, which no scaling applies to).
    """
    offset, rate, curvature = climb
    return Reference(
        flown.position + offset,
        flown.velocity + rate,
        flown.acceleration + curvature,
        flown.quaternion,
        flown.angular_velocity,
        flown.angular_acceleration,
    )


def _on_descent(flown: Reference, descent: DescentProfile, base: FloatArray) -> Reference:
    """``flown`` (the scaled trajectory) with the landing profile's position, velocity and
    acceleration (which no scaling applies to).
    """
    profile = descent.reference(base)
    return Reference(
        profile.position,
        profile.velocity,
        profile.acceleration,
        flown.quaternion,
        flown.angular_velocity,
        flown.angular_acceleration,
    )


__all__ = [
    "ControlOutput",
    "ControlParams",
    "Controller",
    "DEFAULT_INTEGRAL_LIMIT",
    "DEFAULT_INTEGRAL_RATIO",
    "FEEDFORWARD_MODELS",
    "INTEGRAL_MARGIN",
    "PAYLOAD_FRACTION",
    "GAIN_MODES",
    "Gains",
    "GainsError",
    "attitude_errors",
    "compute_wrench",
    "integral_force",
    "wrench_and_rotation",
    "integrate_error",
    "SAFE_BLIND_DESCENT",
    "SAFE_LARGEST_LIFT",
    "SAFE_LEVEL_DESCENT",
    "SAFE_THRUST_CUT",
]
