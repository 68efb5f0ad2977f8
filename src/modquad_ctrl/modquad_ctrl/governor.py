"""Reference scaling and the reference governor.

**Scaling a reference by s in [0, 1]** towards a base attitude R_b (level, :mod:`.flight_phases`):
the position and velocity are kept, the linear acceleration feed-forward becomes s a, and the
attitude moves the fraction s of the way from R_b along the geodesic,

    R_s = R_b Exp(s phi),  phi = Log(R_b^T R),

with the body rates and angular acceleration of that curve for a constant s,

    w_s = s J_r(s phi) J_r(phi)^-1 w,   w_s' = s J_r(s phi) J_r(phi)^-1 w'

(J_r the right Jacobian of SO(3): w = J_r(phi) phi' for R = R_b Exp(phi); the second line
neglects the rate of change of the Jacobians, which vanishes at s = 0 and s = 1). s = 1 is the
reference itself, s = 0 the base reference: level, no attitude, angular or linear acceleration
feed-forward.

**The governor** (issue 15): with the thrust limits binding, the wrench the controller demands,
feed-forward + feedback, may lie outside the reachable set R = {W F : |F_i| <= T_i}. Rather than
let the allocation saturate, the governor slows the reference, in two parts:

* each period, the **acceleration feed-forward** (the reference's linear and angular
  acceleration, the terms M a and J_S R^T R_d w_d' of the control law) is flown at the largest
  share sigma in [0, 1] that keeps u_fb + sigma u_ff in R: u_fb the wrench without those terms
  (position and attitude feedback, the weight, the gyroscopic term), u_ff the rest. The wrench is
  affine in sigma, so the allocator's reachability certificate
  (:meth:`~.fault_tolerant.FaultTolerantAllocator.reachable_fraction`: the lower end solved
  exactly, the upper end bounded by a support-function certificate) gives sigma exactly, and the
  controller flies u_fb + sigma u_ff -- exactly reachable, so the allocation keeps every priority
  level whole. The pose reference is not moved (a reference that jumps back would add feedback
  torque, the opposite of what is wanted); when u_fb itself is out of reach sigma = 0 and the
  lexicographic allocation decides what is kept.
* over time, the **attitude excursion** is scaled by a factor g (the reference scaled towards
  the base as above): g falls at ``rate`` per second while even the feedback alone is out of
  reach (sigma = 0), is held while the feed-forward is cut in part, and rises back at the same
  rate while sigma = 1. So a reference the structure cannot follow is flown smaller (its
  angular accelerations scale with g) and recovers smoothly when it can; a feed-forward cut
  alone does not shrink the attitude reference (on the 6 x 5 case1 block at 0.65 of its max
  thrusts on the aggressive reference, that keeps every allocation exact with the attitude
  tracking of the ungoverned flight, where a g falling with any cut flew it 40 % smaller).

The governor scale reported is min(g, sigma). Cost: nothing beyond the allocation while pinv(W) u
keeps every limit (the fast path); one more control-law evaluation and one certificate (a few
dual Newton solves on 6 variables) otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.geometry import quaternion_multiply, skew

from .trajectories import Reference

FloatArray = npt.NDArray[np.float64]

#: 1/s: default rate of the governor's attitude factor (1 -> 0 in 1 s, the phase blend time).
DEFAULT_GOVERNOR_RATE = 1.0
_SMALL_ANGLE = 1e-6  # rad, below which the Jacobians use their series


class GovernorError(ModquadError):
    """A governor setting is out of its range."""


def _conjugate(q: FloatArray) -> FloatArray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def rotation_log(q: FloatArray) -> FloatArray:
    """The rotation vector phi (3,) rad, |phi| <= pi, of unit quaternion ``q`` (w, x, y, z)."""
    w, v = float(q[0]), np.asarray(q[1:4], dtype=np.float64)
    if w < 0.0:
        w, v = -w, -v
    norm = math.sqrt(float(v @ v))
    if norm < 1e-12:
        return 2.0 * v  # first order
    return (2.0 * math.atan2(norm, w) / norm) * v


def rotation_exp(phi: FloatArray) -> FloatArray:
    """Unit quaternion (w, x, y, z) of the rotation vector ``phi`` (3,) rad."""
    angle = math.sqrt(float(phi @ phi))
    if angle < 1e-12:
        q = np.array([1.0, 0.5 * phi[0], 0.5 * phi[1], 0.5 * phi[2]])
        return q / math.sqrt(float(q @ q))
    half = 0.5 * angle
    return np.concatenate([[math.cos(half)], (math.sin(half) / angle) * phi])


def right_jacobian(phi: FloatArray) -> FloatArray:
    """J_r(phi) (3, 3): body rates w = J_r(phi) phi' of R = R_b Exp(phi)."""
    angle = math.sqrt(float(phi @ phi))
    k = skew(phi)
    if angle < _SMALL_ANGLE:
        return np.eye(3) - 0.5 * k + (k @ k) / 6.0
    a = (1.0 - math.cos(angle)) / angle**2
    b = (angle - math.sin(angle)) / angle**3
    return np.eye(3) - a * k + b * (k @ k)


def right_jacobian_inverse(phi: FloatArray) -> FloatArray:
    """J_r(phi)^-1 (3, 3) (|phi| < pi)."""
    angle = math.sqrt(float(phi @ phi))
    k = skew(phi)
    if angle < _SMALL_ANGLE:
        return np.eye(3) + 0.5 * k + (k @ k) / 12.0
    c = 1.0 / angle**2 - (1.0 + math.cos(angle)) / (2.0 * angle * math.sin(angle))
    return np.eye(3) + 0.5 * k + c * (k @ k)


def scaled_reference(reference: Reference, base: npt.ArrayLike, s: float) -> Reference:
    """``reference`` scaled by ``s`` in [0, 1] towards the ``base`` attitude (w, x, y, z)
    (module docstring). ``s = 1`` returns ``reference`` itself.
    """
    if s >= 1.0:
        return reference
    q_base = np.asarray(base, dtype=np.float64)
    zero = np.zeros(3)
    if s <= 0.0:
        return Reference(reference.position, reference.velocity, zero, q_base, zero, zero.copy())
    phi = rotation_log(quaternion_multiply(_conjugate(q_base), reference.quaternion))
    quaternion = quaternion_multiply(q_base, rotation_exp(s * phi))
    rates = s * right_jacobian(s * phi) @ right_jacobian_inverse(phi)
    return Reference(
        reference.position,
        reference.velocity,
        s * reference.acceleration,
        quaternion,
        rates @ reference.angular_velocity,
        rates @ reference.angular_acceleration,
    )


@dataclass
class ReferenceGovernor:
    """The governor's memory: the attitude factor g in [0, 1] (module docstring).

    Attributes
    ----------
    rate : 1/s, how fast g falls while the feed-forward is cut and rises back (> 0).
    factor : g, the share of the (blended) attitude excursion flown.
    """

    rate: float = DEFAULT_GOVERNOR_RATE
    factor: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise GovernorError(f"governor rate must be finite and > 0 1/s, got {self.rate}")

    def advance(self, sigma: float, dt: float) -> None:
        """After a period of ``dt`` s in which the feed-forward was flown at ``sigma``: g falls
        by ``rate`` dt when sigma = 0, rises by it when sigma = 1, else stays (clipped to
        [0, 1]).
        """
        step = self.rate * dt
        if sigma >= 1.0:
            self.factor = min(self.factor + step, 1.0)
        elif sigma <= 0.0:
            self.factor = max(self.factor - step, 0.0)

    def reset(self) -> None:
        """Forget the memory (a new flight): g = 1."""
        self.factor = 1.0


__all__ = [
    "DEFAULT_GOVERNOR_RATE",
    "GovernorError",
    "ReferenceGovernor",
    "right_jacobian",
    "right_jacobian_inverse",
    "rotation_exp",
    "rotation_log",
    "scaled_reference",
]
