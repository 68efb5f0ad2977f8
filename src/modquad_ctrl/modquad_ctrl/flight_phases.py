"""Flight phases of a structure: on_ground -> takeoff -> flight -> landing -> landed.

The phase is derived from two things only, both of which a real vehicle has: the **measured
state** (the /odom height z above ``ground_height`` and the vertical speed) and the **commanded
lift** L, the world-z component of the force the previous command allocated (N), compared with
the weight M g. Neither the simulator's contact flag nor its ground truth is used. Requests
(``takeoff``, ``land``: the node's services, the runner's ``land_at``) only say what the
operator wants; a request the current phase cannot take is refused with a reason.

========== ============================================== =====================================
phase      what the controller flies                      leaves when
========== ============================================== =====================================
on_ground  idle: zero thrust, module angles held          take-off requested -> takeoff
           (auto_takeoff: requested at the first state)
takeoff    the **base reference**: level at the yaw the   lift-off (z > ground + liftoff_height)
           structure had on the ground, the trajectory's  starts the blend; blend = 1 -> flight;
           position, no feed-forward (no attitude,        touchdown -> landed
           angular or linear acceleration reference);
           after lift-off the trajectory's attitude and
           feed-forward are blended in over blend_time
flight     the trajectory (scaled by the reference        land requested -> landing;
           governor)                                      touchdown -> landed
landing    a descent profile from where the structure     touchdown -> landed
           was (speed <= descent_speed, slowing
           linearly to touchdown_speed over the last
           slowdown_height), attitude blended back to
           the base over blend_time
landed     idle                                           take-off requested -> takeoff
========== ============================================== =====================================

*Touchdown*: z <= ground + contact_height and L < M g (the controller no longer holds the
weight) for touchdown_time s in a row. The blend b in [0, 1] is the share of the trajectory's
attitude and feed-forward in the flown reference (0 on the ground; a smoothstep in time after
lift-off and, downwards, after a landing request); the reference governor may scale it further
(:mod:`.governor`). *Airborne* (:attr:`FlightPhase.airborne`) is takeoff, flight and landing:
the phases in which the controller holds the structure up and a parameter change could bring it
down.

*Climb*: at the take-off request the position reference is the trajectory's plus an offset o,
o(0) = (where the structure is) - (the trajectory's point), that decays to 0 as o(0) (1 -
smoothstep(t / T)), T = max(blend_time, 1.5 |o(0)| / climb_speed) (1.5: the smoothstep's
steepest slope), with its velocity and acceleration added to the reference's (the climb's own
feed-forward, which no blend or governor scales). So the reference starts where the structure
is and joins the trajectory at no more than climb_speed: no step of a metre for the position
loop and its integral to wind up on, and the climb's upward acceleration lifts the structure off
at once.

A structure whose first state is above the contact height (a runner started trimmed on the
reference, a controller restarted in flight) starts in flight with b = 1.

The descent profile is advanced once per control period (deterministic for a given state
sequence): the vertical reference speed follows v*(h) = -clip(touchdown_speed + k h,
touchdown_speed, descent_speed) (h the reference height above the ground, k = (descent_speed -
touchdown_speed) / slowdown_height) with its change limited to landing_acceleration, down to
landing_floor below the ground, where it stops at that acceleration (so on contact the position
loop asks for less than the weight and the touchdown is detected).
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError

from .trajectories import Reference

FloatArray = npt.NDArray[np.float64]


class FlightPhaseError(ModquadError):
    """A phase setting is out of its range."""


class FlightPhase(enum.Enum):
    """The phases of the module docstring (``value``: the name on /diagnostics and in JSON)."""

    ON_GROUND = "on_ground"
    TAKEOFF = "takeoff"
    FLIGHT = "flight"
    LANDING = "landing"
    LANDED = "landed"

    @property
    def airborne(self) -> bool:
        """Whether the controller holds the structure up in this phase (takeoff, flight,
        landing): the phases in which a flight-affecting parameter change is unsafe.
        """
        return self in _AIRBORNE

    @property
    def idle(self) -> bool:
        """Whether the controller commands zero thrust (on_ground, landed)."""
        return not self.airborne


_AIRBORNE = frozenset((FlightPhase.TAKEOFF, FlightPhase.FLIGHT, FlightPhase.LANDING))


@dataclass(frozen=True)
class PhaseSettings:
    """Thresholds and speeds of the phases (module docstring).

    Attributes
    ----------
    ground_height : m, world z of the mass centre resting on the ground (the simulator's: 0).
    contact_height : m above it within which the structure may be on the ground (several
        position-noise stds: 6 x 5 mm).
    liftoff_height : m above it that counts as lift-off (the study's lift-off metric: 0.05).
    blend_time : s over which the reference is blended in after lift-off (and out on landing).
    touchdown_time : s of contact with a commanded lift below the weight that is a touchdown.
    descent_speed : m/s, landing descent speed (<= 0.5).
    touchdown_speed : m/s, reference speed at the ground (<= 0.3).
    slowdown_height : m above the ground over which the descent slows to touchdown_speed.
    landing_acceleration : m/s^2, largest change rate of the descent speed.
    landing_floor : m below the ground where the descent reference stops.
    climb_speed : m/s, the largest speed of the take-off climb offset.
    auto_takeoff : request a take-off at the first state (the structure flies on its own, as
        every flight of the study and the demo does); False: wait for :meth:`request_takeoff`.
    """

    ground_height: float = 0.0
    contact_height: float = 0.03
    liftoff_height: float = 0.05
    blend_time: float = 1.0
    touchdown_time: float = 0.1
    descent_speed: float = 0.4
    touchdown_speed: float = 0.2
    slowdown_height: float = 0.5
    landing_acceleration: float = 1.0
    landing_floor: float = 0.1
    climb_speed: float = 0.5
    auto_takeoff: bool = True

    def __post_init__(self) -> None:
        if not math.isfinite(self.ground_height):
            raise FlightPhaseError(f"ground_height must be finite (m), got {self.ground_height}")
        positive = (
            ("contact_height", 1.0),
            ("liftoff_height", 10.0),
            ("blend_time", 60.0),
            ("touchdown_time", 10.0),
            ("descent_speed", MAX_DESCENT_SPEED),
            ("touchdown_speed", MAX_TOUCHDOWN_SPEED),
            ("slowdown_height", 100.0),
            ("landing_acceleration", 10.0),
            ("landing_floor", 1.0),
            ("climb_speed", 5.0),
        )
        for name, largest in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= largest):
                raise FlightPhaseError(f"{name} must be in (0, {largest:g}], got {value}")
        if self.liftoff_height <= self.contact_height:
            raise FlightPhaseError(
                f"liftoff_height ({self.liftoff_height} m) must exceed contact_height "
                f"({self.contact_height} m)"
            )
        if self.touchdown_speed > self.descent_speed:
            raise FlightPhaseError(
                f"touchdown_speed ({self.touchdown_speed} m/s) must not exceed descent_speed "
                f"({self.descent_speed} m/s)"
            )


#: m/s: the landing descent limit and the touchdown limit (the issue's requirements).
MAX_DESCENT_SPEED = 0.5
MAX_TOUCHDOWN_SPEED = 0.3


def smoothstep(x: float) -> float:
    """3 x^2 - 2 x^3 on [0, 1] (0 below, 1 above): a blend with zero slope at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def yaw_of(quaternion: npt.ArrayLike) -> float:
    """Yaw (rad) of a quaternion (w, x, y, z): the heading of the structure x axis in world."""
    w, x, y, z = (float(v) for v in np.asarray(quaternion, dtype=np.float64))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def level_quaternion(yaw: float) -> FloatArray:
    """(w, x, y, z) of the level attitude at ``yaw`` rad."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


@dataclass
class DescentProfile:
    """The landing reference (module docstring): hold (x, y), descend in z.

    Attributes
    ----------
    position : (3,) m, world, the current reference point.
    speed : m/s, the current vertical reference speed (negative: down).
    acceleration : m/s^2, the vertical reference acceleration of the last advance.
    """

    position: FloatArray
    speed: float
    acceleration: float = 0.0

    def target_speed(self, settings: PhaseSettings, dt: float = 0.0) -> float:
        """v*(h) of the module docstring, m/s (<= 0), at the height the current speed reaches
        in ``dt`` s: also no faster than the speed that stops at the floor with the landing
        acceleration.
        """
        height = float(self.position[2]) + self.speed * dt - settings.ground_height
        slope = (settings.descent_speed - settings.touchdown_speed) / settings.slowdown_height
        speed = settings.touchdown_speed + slope * max(height, 0.0)
        speed = min(max(speed, settings.touchdown_speed), settings.descent_speed)
        above_floor = max(height + settings.landing_floor, 0.0)
        return -min(speed, math.sqrt(2.0 * settings.landing_acceleration * above_floor))

    def advance(self, dt: float, settings: PhaseSettings) -> None:
        """One control period of ``dt`` s."""
        step = settings.landing_acceleration * dt
        target = self.target_speed(settings, dt)
        new_speed = self.speed + min(max(target - self.speed, -step), step)
        floor = settings.ground_height - settings.landing_floor
        z = float(self.position[2]) + 0.5 * (self.speed + new_speed) * dt
        if z <= floor:  # the last step's rounding: stop there
            z, new_speed = floor, max(new_speed, 0.0)
        self.acceleration = (new_speed - self.speed) / dt if dt > 0 else 0.0
        self.speed = new_speed
        self.position = np.array([self.position[0], self.position[1], z])

    def reference(self, quaternion: FloatArray) -> Reference:
        """The profile as a :class:`Reference` at attitude ``quaternion`` (rates zero)."""
        zero = np.zeros(3)
        return Reference(
            self.position.copy(),
            np.array([0.0, 0.0, self.speed]),
            np.array([0.0, 0.0, self.acceleration]),
            np.asarray(quaternion, dtype=np.float64),
            zero,
            zero.copy(),
        )


@dataclass
class ClimbOffset:
    """The take-off climb (module docstring): o(t) = o(0) (1 - smoothstep(t / T)).

    Attributes
    ----------
    start : (3,) m, o(0), world.
    duration : T, s.
    elapsed : s since the take-off request.
    """

    start: FloatArray
    duration: float
    elapsed: float = 0.0

    @classmethod
    def towards(
        cls, position: npt.ArrayLike, target: npt.ArrayLike, settings: PhaseSettings
    ) -> ClimbOffset:
        """From the structure's ``position`` (3,) to the trajectory's ``target`` (3,), m."""
        start = np.asarray(position, dtype=np.float64) - np.asarray(target, dtype=np.float64)
        distance = float(np.linalg.norm(start))
        return cls(start, max(settings.blend_time, 1.5 * distance / settings.climb_speed))

    @property
    def done(self) -> bool:
        """Whether the offset has decayed to 0."""
        return self.elapsed >= self.duration

    def sample(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(o, o', o'') (3,) m, m/s, m/s^2 now."""
        x = min(self.elapsed / self.duration, 1.0)
        shape = 1.0 - x * x * (3.0 - 2.0 * x)
        rate = -6.0 * x * (1.0 - x) / self.duration
        curvature = -(6.0 - 12.0 * x) / self.duration**2 if x < 1.0 else 0.0
        return self.start * shape, self.start * rate, self.start * curvature

    def advance(self, dt: float) -> None:
        """One control period of ``dt`` s."""
        self.elapsed += dt


@dataclass
class PhaseTracker:
    """The phase machine of the module docstring, advanced once per control period.

    Attributes
    ----------
    settings : :class:`PhaseSettings`.
    phase : the current phase (None before the first state).
    blend : b in [0, 1], the trajectory's share of the flown reference.
    base_yaw : rad, yaw of the base reference (the ground attitude at take-off, the reference's
        at a landing request).
    descent : the landing profile (landing phase only).
    climb : the take-off climb offset (takeoff phase only).
    phase_time : s spent in the current phase.
    lifted_off : whether the structure left the ground since the last take-off request.
    """

    settings: PhaseSettings
    phase: FlightPhase | None = None
    blend: float = 0.0
    base_yaw: float = 0.0
    descent: DescentProfile | None = None
    climb: ClimbOffset | None = None
    phase_time: float = 0.0
    lifted_off: bool = False
    _takeoff_requested: bool = False
    _land_requested: bool = False
    _blend_from: float = 0.0
    _blend_target: float = 0.0
    _blend_clock: float = 0.0
    _contact_time: float = 0.0

    @property
    def airborne(self) -> bool:
        """Whether the phase is takeoff, flight or landing (False before the first state)."""
        return self.phase is not None and self.phase.airborne

    def in_contact(self, state: npt.ArrayLike) -> bool:
        """Whether ``state`` (13,) is within contact_height of the ground."""
        height = float(np.asarray(state, dtype=np.float64)[2]) - self.settings.ground_height
        return height <= self.settings.contact_height

    def request_takeoff(self) -> str | None:
        """Ask for a take-off; None when accepted, else why not (only on the ground)."""
        if self.phase is None or self.phase in (FlightPhase.ON_GROUND, FlightPhase.LANDED):
            self._takeoff_requested = True
            return None
        return f"cannot take off in phase {self.phase.value}: already airborne"

    def request_land(self) -> str | None:
        """Ask for a landing; None when accepted, else why not (only while airborne)."""
        if self.phase in (FlightPhase.TAKEOFF, FlightPhase.FLIGHT):
            self._land_requested = True
            return None
        if self.phase is FlightPhase.LANDING:
            return "already landing"
        name = "no state yet" if self.phase is None else f"phase {self.phase.value}"
        return f"cannot land: not airborne ({name})"

    def update(
        self,
        state: npt.ArrayLike,
        lift: float,
        weight: float,
        dt: float,
        reference_position: npt.ArrayLike | None = None,
        reference_yaw: float | None = None,
    ) -> FlightPhase:
        """Advance the machine by one control period from the measured ``state`` (13,) and the
        previous command's world-z ``lift`` (N) against ``weight`` (N); ``dt`` s is the period
        before the next call; ``reference_position`` (3,) m the trajectory's point now (where
        the take-off climb goes; None: straight up from where the structure is),
        ``reference_yaw`` (rad) the yaw of the reference now flown (the landing's base yaw).
        Returns the phase for this period.
        """
        s = np.asarray(state, dtype=np.float64)
        settings = self.settings
        height = float(s[2]) - settings.ground_height
        if self.phase is None:
            self.base_yaw = yaw_of(s[6:10])
            if height <= settings.contact_height:
                self._enter(FlightPhase.ON_GROUND)
                if settings.auto_takeoff:
                    self._takeoff_requested = True
            else:
                self._enter(FlightPhase.FLIGHT)
                self.lifted_off, self.blend, self._blend_target = True, 1.0, 1.0
        contact = height <= settings.contact_height
        self._contact_time = (
            self._contact_time + dt if contact and lift < weight and self.lifted_off else 0.0
        )
        touchdown = self._contact_time >= settings.touchdown_time - 1e-12
        phase = self.phase
        if phase in (FlightPhase.ON_GROUND, FlightPhase.LANDED):
            if self._takeoff_requested:
                self._takeoff_requested = False
                self.base_yaw = yaw_of(s[6:10])
                self.lifted_off, self.blend, self._blend_target = False, 0.0, 0.0
                target = s[0:3] if reference_position is None else reference_position
                self.climb = ClimbOffset.towards(s[0:3], target, settings)
                self._enter(FlightPhase.TAKEOFF)
        elif touchdown:
            self._enter(FlightPhase.LANDED)
            self.blend = self._blend_target = 0.0
            self.descent, self.climb, self._land_requested = None, None, False
        elif phase is FlightPhase.TAKEOFF and self._land_requested and not self.lifted_off:
            self._land_requested = False  # the take-off is aborted on the ground
            self._enter(FlightPhase.LANDED)
            self.blend = self._blend_target = 0.0
            self.climb = None
        elif phase in (FlightPhase.TAKEOFF, FlightPhase.FLIGHT) and self._land_requested:
            self._land_requested = False
            if reference_yaw is not None and self.blend > 0.0:
                self.base_yaw = reference_yaw
            self.descent = DescentProfile(s[0:3].copy(), min(float(s[5]), 0.0))
            self.climb = None
            self._start_blend(0.0)
            self._enter(FlightPhase.LANDING)
        elif phase is FlightPhase.TAKEOFF and not self.lifted_off:
            if height > settings.liftoff_height:
                self.lifted_off = True
                self._start_blend(1.0)
        self._advance_blend(dt)
        if self.phase is FlightPhase.TAKEOFF and self.climb is not None:
            if self.lifted_off and self.blend >= 1.0 and self.climb.done:
                self._enter(FlightPhase.FLIGHT)
                self.climb = None
        if self.phase is FlightPhase.TAKEOFF and self.climb is not None:
            self.climb.advance(dt)
        if self.phase is FlightPhase.LANDING and self.descent is not None:
            self.descent.advance(dt, settings)
        self.phase_time += dt
        assert self.phase is not None
        return self.phase

    def _enter(self, phase: FlightPhase) -> None:
        self.phase, self.phase_time = phase, 0.0

    def _start_blend(self, towards: float) -> None:
        self._blend_from, self._blend_target, self._blend_clock = self.blend, towards, 0.0

    def _advance_blend(self, dt: float) -> None:
        target = self._blend_target
        if self.blend == target:
            return
        self._blend_clock += dt
        x = smoothstep(self._blend_clock / self.settings.blend_time)
        self.blend = self._blend_from + (target - self._blend_from) * x
        if x >= 1.0:
            self.blend = target

    def base_quaternion(self) -> FloatArray:
        """(w, x, y, z) of the base reference: level at :attr:`base_yaw`."""
        return level_quaternion(self.base_yaw)


__all__ = [
    "ClimbOffset",
    "DescentProfile",
    "FlightPhase",
    "FlightPhaseError",
    "MAX_DESCENT_SPEED",
    "MAX_TOUCHDOWN_SPEED",
    "PhaseSettings",
    "PhaseTracker",
    "level_quaternion",
    "smoothstep",
    "yaw_of",
]
