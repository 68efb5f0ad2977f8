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
flight): :class:`BlindDescent` flies an open-loop descent from the last good state -- the last
good attitude held with no torque, a world-z force M (g + a) with a the acceleration of the
landing profile of :mod:`.flight_phases` started from the last good height and vertical speed;
when that profile has gone ``landing_floor`` below the ground the thrust is ramped to zero over
:data:`BLIND_RAMP_DOWN` s. Without a measurement nothing corrects drift, so the descent is at the
touchdown speed all the way (the profile's slow-down height is the whole height). The next good
/odom ends it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import quaternion_to_rotation
from modquad_common.structure import allocation_matrix

from .flight_phases import PhaseSettings
from .reachability import largest_reachable_fraction

FloatArray = npt.NDArray[np.float64]

#: Relative residual below which the level-hover wrench counts as in the range of W_u.
HOVER_RANGE_TOLERANCE = 1e-9
#: s over which the open-loop descent ramps the thrust to zero once its profile is down.
BLIND_RAMP_DOWN = 1.0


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
    """The open-loop descent of the /odom-loss failsafe (module docstring).

    Attributes
    ----------
    quaternion : (4,) the last good attitude (w, x, y, z), held.
    height : m, the estimated height of the mass centre (world z), integrated open-loop.
    speed : m/s, the estimated vertical speed (negative: down).
    settings : the phase settings (ground height, touchdown speed, landing acceleration and
        floor).
    ramp : s spent ramping the thrust down once the estimate is down (0 before).
    """

    quaternion: FloatArray
    height: float
    speed: float
    settings: PhaseSettings
    ramp: float = 0.0

    @classmethod
    def start(cls, state: npt.ArrayLike, settings: PhaseSettings) -> BlindDescent:
        """From the last good state (13,): its height, vertical speed (capped at 0: an open-loop
        climb is not continued) and attitude.
        """
        s = np.asarray(state, dtype=np.float64)
        return cls(s[6:10].copy(), float(s[2]), min(float(s[5]), 0.0), settings)

    @property
    def down(self) -> bool:
        """Whether the thrust has been ramped to zero."""
        return self.ramp >= BLIND_RAMP_DOWN

    def wrench(
        self, mass: float, gravity: float, dt: float, trim: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> FloatArray:
        """The wrench (6,) [N; N m] of the next period of ``dt`` s, structure frame (the held
        attitude): R^T ((0, 0, M (g + a)) + trim) r, zero torque; a brings the estimated speed
        to the touchdown speed at the landing acceleration (never upwards: no stop that could
        lift a structure already down), r the ramp-down factor in [0, 1] once the estimate is
        ``landing_floor`` below the ground; ``trim`` (3,) N, world, the integral action's force
        learned in flight (a payload, a steady wind).
        """
        settings = self.settings
        acceleration, factor = 0.0, 1.0
        if self.height > settings.ground_height - settings.landing_floor:
            target = -settings.touchdown_speed
            step = settings.landing_acceleration * dt
            new_speed = self.speed + min(max(target - self.speed, -step), step)
            acceleration = (new_speed - self.speed) / dt if dt > 0 else 0.0
            self.height += 0.5 * (self.speed + new_speed) * dt
            self.speed = new_speed
        else:
            self.ramp = min(self.ramp + dt, BLIND_RAMP_DOWN)
            factor = 1.0 - self.ramp / BLIND_RAMP_DOWN
        force = np.asarray(trim, dtype=np.float64) + [0.0, 0.0, mass * (gravity + acceleration)]
        rotation = quaternion_to_rotation(self.quaternion)
        return np.concatenate([rotation.T @ (factor * force), np.zeros(3)])


__all__ = [
    "BLIND_RAMP_DOWN",
    "BlindDescent",
    "HOVER_RANGE_TOLERANCE",
    "LevelHoverAllocation",
    "line_distance",
]
