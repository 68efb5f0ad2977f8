"""Failed flights: which flights of the study did not fly the reference at all.

The classes (fixed with issue 18, before the regenerated flights were looked at), checked in
this order, the first that applies wins:

* ``diverged``: some state is not finite, or after the take-off window the position error
  exceeds :data:`DIVERGED_POSITION_ERROR` (m) or the attitude error
  :data:`DIVERGED_ATTITUDE_ERROR` (rad) -- the structure no longer follows the reference (in the
  take-off window the error is up to the 1 m climb from the ground to the reference);
* ``never lifted``: the true height never rises :data:`LIFT_OFF_HEIGHT` above its start within
  the take-off window (every figure after the window would measure a structure on the ground);
* ``touched down``: after lift-off the true height comes back within :data:`GROUND_CONTACT` of
  the ground (no reference of the study asks for a landing);
* ``ok`` otherwise.

A structure counts as failed in a regime when any of its flights (noise seeds) failed; the
report ranks failed structures worst (tied) and gives the correlation without them beside.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from modquad_bringup.runner import GROUND_CONTACT, LIFT_OFF_HEIGHT
from modquad_common.errors import ModquadError

OK = "ok"
NEVER_LIFTED = "never lifted"
TOUCHED_DOWN = "touched down"
DIVERGED = "diverged"
#: Every outcome, the failures after "ok".
OUTCOMES = (OK, NEVER_LIFTED, TOUCHED_DOWN, DIVERGED)
#: m: a position error above this after lift-off is a divergence.
DIVERGED_POSITION_ERROR = 1.0
#: rad (90 deg): an attitude error above this after lift-off is a divergence.
DIVERGED_ATTITUDE_ERROR = 0.5 * math.pi


class FlightOutcomeError(ModquadError):
    """Traces a flight outcome cannot be read from (shapes, no sample)."""


def classify_flight(
    times: npt.ArrayLike,
    heights: npt.ArrayLike,
    position_errors: npt.ArrayLike,
    attitude_errors: npt.ArrayLike,
    takeoff: float,
) -> str:
    """The outcome (one of :data:`OUTCOMES`) of a flight started on the ground.

    Parameters
    ----------
    times : (N,) s, increasing.
    heights : (N,) m, true z of the structure (world, ground at z = 0).
    position_errors : (N,) m, ||p - p_ref||.
    attitude_errors : (N,) rad, geodesic angle to the reference attitude.
    takeoff : s, end of the take-off window (lift-off must happen by then).
    """
    t = np.asarray(times, dtype=np.float64)
    z = np.asarray(heights, dtype=np.float64)
    e_p = np.asarray(position_errors, dtype=np.float64)
    e_r = np.asarray(attitude_errors, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or any(a.shape != t.shape for a in (z, e_p, e_r)):
        raise FlightOutcomeError(
            f"times, heights and errors must be (N,) with N >= 1, got "
            f"{t.shape}, {z.shape}, {e_p.shape}, {e_r.shape}"
        )
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(e_p)) and np.all(np.isfinite(e_r))):
        return DIVERGED
    after = t >= takeoff - 1e-12
    if np.any(e_p[after] > DIVERGED_POSITION_ERROR) or np.any(
        e_r[after] > DIVERGED_ATTITUDE_ERROR
    ):
        return DIVERGED
    lifted = np.flatnonzero(z > z[0] + LIFT_OFF_HEIGHT)
    if not lifted.size or t[lifted[0]] > takeoff:
        return NEVER_LIFTED
    if np.any(z[int(lifted[0]) :] <= GROUND_CONTACT):
        return TOUCHED_DOWN
    return OK


def failed(outcome: str) -> bool:
    """Whether ``outcome`` is a failure (anything but "ok")."""
    if outcome not in OUTCOMES:
        raise FlightOutcomeError(f"unknown outcome {outcome!r}; one of {', '.join(OUTCOMES)}")
    return outcome != OK
