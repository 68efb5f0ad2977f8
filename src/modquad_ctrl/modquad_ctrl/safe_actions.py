"""Safe actions when the structure cannot fly its reference, split by physics, and the open-loop
descent of the /odom-loss failsafe.

**Under-actuated** (the usable modules are collinear, rank W_u < 6): which safe action exists
depends on where the mass centre is with respect to their line (distance c):

* c = 0 (more precisely: the level-hover wrench [0, 0, M g; 0, 0, 0], less what stuck modules
  push, lies in the range of W_u): a **level hover exists**. :class:`LevelHoverAllocation`
  allocates the projection of the demanded wrench onto that range (the torque about the line,
  which no module can give, is dropped; a level attitude needs none) within the thrust limits,
  and the controller lands (descent <= 0.5 m/s, :mod:`.flight_phases`).
* c != 0: no level equilibrium exists -- any thrust of the line's modules that carries the weight
  has a torque about the mass centre that nothing can balance, so a partial thrust rolls the
  structure over. The safe action is a **thrust cut** (angles held): the structure falls from
  where it is (the impact speed is about sqrt(2 g h): measured from 0.5 m and 2 m in
  ``benchmarks/bench_fault_flights.py``).

**weight_not_carried** (over-actuated, but the limits cannot carry the weight): the
lexicographic allocation keeps the largest world-z thrust first and the attitude with what
remains (:mod:`.thrust_limited`), so the structure sinks level; the touchdown speed is reported.

**/odom loss** (no /odom for ``odom_timeout`` of the node's clock, or a non-finite one in
flight): :class:`BlindDescent` flies an open-loop descent from the last good state -- a world-z
force M (g + a) with a the acceleration of a descent at the touchdown speed, started from the
last good height and vertical speed, and the attitude held at the last good one; when the
estimated height is ``landing_floor`` plus :data:`BLIND_HEIGHT_MARGIN` of the start height below
the ground the thrust is ramped to zero over :data:`BLIND_RAMP_DOWN` s. Without a measurement
nothing corrects drift, so the descent is at the touchdown speed all the way. The next good
/odom ends it.

The estimate is dead reckoning on the **time each command is in force** (the node's clock, not
counted periods): every call first advances height, vertical speed, body rates and the small
rotation from the held attitude under the command in force since the previous call (at the
start: the last tracking command, which the vehicle holds through the silence), over the
elapsed time however late the call is, then chooses the next command from the advanced
estimate -- the vertical acceleration that brings the speed to the touchdown speed (at most the
landing acceleration) and the torque -J omega / T that damps the estimated rates. Both time
constants are at least twice the last hold (the elapsed time), so a loop on the estimate stays
stable when the calls come late (a PD on the estimated rotation diverged under load: the
commands reach the vehicle later than their stamps). So a late call does not stretch
an acceleration meant for one period into a faster descent, and the torque the last tracking
command keeps applying through the silence (feedback on a state that is gone) is taken back
instead of leaving the structure spinning.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import quaternion_to_rotation, skew
from modquad_common.structure import allocation_matrix

from .flight_phases import PhaseSettings
from .reachability import largest_reachable_fraction

FloatArray = npt.NDArray[np.float64]

#: Relative residual below which the level-hover wrench counts as in the range of W_u.
HOVER_RANGE_TOLERANCE = 1e-9
#: s over which the open-loop descent ramps the thrust to zero once its profile is down.
BLIND_RAMP_DOWN = 1.0
#: Fraction of the start height (above the ground) the open-loop descent goes on below the
#: ground before the ramp-down, beyond ``landing_floor``: its start is one noisy /odom sample
#: (a vertical-speed error of a few cm/s over a descent at 0.2 m/s is ~20 % of the height:
#: 0.16 m/s flown for 0.2 m/s estimated in the DDS test), and a thrust ramped down in the air
#: drops the structure, while one still at hover thrust on the ground only sits there.
BLIND_HEIGHT_MARGIN = 0.3
#: s: time constant of the open-loop descent's vertical speed towards the touchdown speed (the
#: acceleration is also bounded by the landing acceleration).
BLIND_SPEED_RESPONSE = 0.1
#: s: time constant of the open-loop descent's rate damping on its estimated rates.
BLIND_RATE_RESPONSE = 0.25


@dataclass(frozen=True, eq=False)
class LevelHoverAllocation:
    """Allocation of a rank-deficient set of usable modules for which a level hover exists.

    Attributes
    ----------
    positions : (k, 3) m, the usable modules (structure frame, mass-centre origin).
    basis : (6, r) orthonormal basis Q of the range of W_u (r = rank W_u).
    """

    positions: FloatArray
    basis: FloatArray
    _reduced: FloatArray = field(repr=False)  # Q^T W_u (r, 3k)

    @classmethod
    def for_modules(
        cls, positions: npt.ArrayLike, stuck_wrench: npt.ArrayLike, weight: float
    ) -> LevelHoverAllocation | None:
        """The allocation for usable modules at ``positions`` (k, 3), or None when no level
        hover exists: when [0, 0, ``weight``; 0] - ``stuck_wrench`` (6,) is not in the range of
        W_u.
        """
        d = np.asarray(positions, dtype=np.float64)
        if d.shape[0] == 0:
            return None
        matrix = allocation_matrix(d)
        u, sigma, _ = np.linalg.svd(matrix, full_matrices=False)
        rank = int(np.count_nonzero(sigma > 1e-9 * sigma[0]))
        basis = u[:, :rank]
        hover = np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0]) - np.asarray(stuck_wrench, float)
        residual = hover - basis @ (basis.T @ hover)
        scale = max(float(np.linalg.norm(hover)), 1e-300)
        if float(np.linalg.norm(residual)) > HOVER_RANGE_TOLERANCE * scale:
            return None
        return cls(d, basis, basis.T @ matrix)

    def allocate(self, target: npt.ArrayLike, limits: npt.ArrayLike) -> FloatArray:
        """Forces (k, 3) N for the projection of ``target`` (6,) [N; N m] onto the range,
        within ``limits`` (k,) N: its min sum |F_i|^2 forces when reachable, else those of the
        largest reachable fraction of it (certified, :mod:`.reachability`).
        """
        reduced_target = self.basis.T @ np.asarray(target, dtype=np.float64)
        fraction = largest_reachable_fraction(
            self._reduced, limits, np.zeros_like(reduced_target), reduced_target
        )
        return fraction.forces


def line_distance(positions: npt.ArrayLike) -> float:
    """c, m: distance of the mass centre (the origin) from the line through collinear
    ``positions`` (k, 3) (the distance to the point itself for one module; nan for none).
    """
    d = np.asarray(positions, dtype=np.float64)
    if d.shape[0] == 0:
        return math.nan
    centre = d.mean(axis=0)
    spread = d - centre
    _, sigma, vt = np.linalg.svd(spread, full_matrices=False)
    if sigma.size == 0 or sigma[0] <= 1e-12:
        return float(np.linalg.norm(centre))
    axis = vt[0]
    return float(np.linalg.norm(centre - (centre @ axis) * axis))


@dataclass
class BlindDescent:
    """The open-loop descent of the /odom-loss failsafe (module docstring): dead reckoning of
    the state under the commands in force, and the next command from that estimate.

    Attributes
    ----------
    quaternion : (4,) the last good attitude (w, x, y, z), held.
    height : m, the estimated height of the mass centre (world z).
    speed : m/s, the estimated vertical speed (world; negative: down).
    settings : the phase settings (ground height, touchdown speed, landing acceleration and
        floor).
    rates : (3,) rad/s, the estimated body rates (structure frame).
    rotation : (3,) rad, the estimated small rotation from the held attitude (structure frame).
    acceleration : m/s^2, the world-z acceleration of the command in force.
    torque : (3,) N m, the torque (structure frame) of the command in force.
    ramp : s spent ramping the thrust down once the estimate is down (0 before).
    floor : m below the ground where the ramp-down starts (``landing_floor`` plus the margin
        of the start height, :data:`BLIND_HEIGHT_MARGIN`).
    """

    quaternion: FloatArray
    height: float
    speed: float
    settings: PhaseSettings
    rates: FloatArray = field(default_factory=lambda: np.zeros(3))
    rotation: FloatArray = field(default_factory=lambda: np.zeros(3))
    acceleration: float = 0.0
    torque: FloatArray = field(default_factory=lambda: np.zeros(3))
    ramp: float = 0.0
    floor: float = 0.0

    @classmethod
    def start(
        cls,
        state: npt.ArrayLike,
        settings: PhaseSettings,
        acceleration: float = 0.0,
        torque: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> BlindDescent:
        """From the last good state (13,) -- its height, vertical speed, attitude and rates --
        and the command in force since: its world-z ``acceleration`` m/s^2 and ``torque`` (3,)
        N m, structure frame (the last tracking command, held until the first failsafe one).
        A climb is not continued: the first command already decelerates it.
        """
        s = np.asarray(state, dtype=np.float64)
        return cls(
            s[6:10].copy(),
            float(s[2]),
            float(s[5]),
            settings,
            rates=s[10:13].copy(),
            acceleration=float(acceleration),
            torque=np.asarray(torque, dtype=np.float64).copy(),
            floor=settings.landing_floor
            + BLIND_HEIGHT_MARGIN * max(float(s[2]) - settings.ground_height, 0.0),
        )

    @property
    def down(self) -> bool:
        """Whether the thrust has been ramped to zero."""
        return self.ramp >= BLIND_RAMP_DOWN

    def advance(self, inertia: npt.ArrayLike, elapsed: float) -> None:
        """Dead reckoning over ``elapsed`` s of the command in force (exact for a constant
        acceleration and torque; the gyroscopic term, second order in the small estimated
        rates, is left out); ``inertia`` (3, 3) kg m^2, structure frame.
        """
        h = max(float(elapsed), 0.0)
        if h == 0.0:
            return
        self.height += self.speed * h + 0.5 * self.acceleration * h * h
        self.speed += self.acceleration * h
        angular = np.linalg.solve(np.asarray(inertia, dtype=np.float64), self.torque)
        self.rotation = self.rotation + self.rates * h + 0.5 * angular * h * h
        self.rates = self.rates + angular * h

    def wrench(
        self,
        mass: float,
        gravity: float,
        inertia: npt.ArrayLike,
        elapsed: float,
        trim: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> FloatArray:
        """The next command's wrench (6,) [N; N m], structure frame, after :meth:`advance` over
        ``elapsed`` s (the node's clock since the command in force was sent, or since the last
        good state for the first): force (R exp(theta))^T ((0, 0, M (g + a)) + trim) r with a
        bringing the estimated speed to the touchdown speed (bounded by the landing
        acceleration) and r the ramp-down factor in [0, 1] once the estimate is
        :attr:`floor` below the ground; torque -J omega / T on the estimated rates.
        ``trim`` (3,) N, world: the integral action's force learned in flight (a payload, a
        steady wind). ``inertia`` (3, 3) kg m^2, structure frame.
        """
        j = np.asarray(inertia, dtype=np.float64)
        self.advance(j, elapsed)
        settings = self.settings
        acceleration, factor = 0.0, 1.0
        if self.height > settings.ground_height - self.floor:
            error = -settings.touchdown_speed - self.speed
            limit = settings.landing_acceleration
            response = max(BLIND_SPEED_RESPONSE, 2.0 * max(float(elapsed), 0.0))
            acceleration = min(max(error / response, -limit), limit)
        else:
            self.ramp = min(self.ramp + max(float(elapsed), 0.0), BLIND_RAMP_DOWN)
            factor = 1.0 - self.ramp / BLIND_RAMP_DOWN
        # what the vehicle does under it (a ramped-down thrust: it falls)
        self.acceleration = factor * (gravity + acceleration) - gravity
        hold = 2.0 * max(float(elapsed), 0.0)  # the next call is likely as late as this one
        torque = factor * (j @ (-self.rates / max(BLIND_RATE_RESPONSE, hold)))
        self.torque = torque
        force = np.asarray(trim, dtype=np.float64) + [0.0, 0.0, mass * (gravity + acceleration)]
        held = quaternion_to_rotation(self.quaternion) @ _small_rotation(self.rotation)
        return np.concatenate([held.T @ (factor * force), torque])


def _small_rotation(vector: FloatArray) -> FloatArray:
    """exp([vector]x) (3, 3) (Rodrigues) of a rotation vector (3,) rad."""
    angle = float(np.linalg.norm(vector))
    k = skew(vector)
    if angle < 1e-12:
        return np.eye(3) + k
    return (
        np.eye(3)
        + (math.sin(angle) / angle) * k
        + ((1.0 - math.cos(angle)) / (angle * angle)) * (k @ k)
    )


__all__ = [
    "BLIND_HEIGHT_MARGIN",
    "BLIND_RAMP_DOWN",
    "BLIND_RATE_RESPONSE",
    "BLIND_SPEED_RESPONSE",
    "BlindDescent",
    "HOVER_RANGE_TOLERANCE",
    "LevelHoverAllocation",
    "line_distance",
]
