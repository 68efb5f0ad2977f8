"""The rigid-body state of a flight structure: the array the simulator integrates and the
controller reads (numpy only, no rclpy).

Body state: a float array (13,) with the layout

    ====== ======== ===========================================================
    index  name     meaning
    ====== ======== ===========================================================
    0:3    p        position of the mass centre, m, world frame
    3:6    v        velocity of the mass centre, m/s, world frame
    6:10   q        attitude quaternion structure -> world, order (w, x, y, z)
    10:13  w        body rates, rad/s, structure frame
    ====== ======== ===========================================================

(ROS messages use the geometry_msgs order (x, y, z, w); the conversion happens only at the ROS
boundary.)
"""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
import numpy.typing as npt

from .errors import ModquadError

FloatArray = npt.NDArray[np.float64]

STATE_SIZE = 13
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
QUATERNION = slice(6, 10)
RATES = slice(10, 13)


class BodyStateError(ModquadError):
    """A body state is unusable: a zero or non-finite quaternion, non-finite entries."""


def make_state(
    position: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
    velocity: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
    quaternion: Sequence[float] | FloatArray = (1.0, 0.0, 0.0, 0.0),
    rates: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
) -> FloatArray:
    """A body state (13,): position m (world), velocity m/s (world), quaternion (w, x, y, z)
    structure -> world (normalised here), body rates rad/s (structure frame).
    """
    q = np.asarray(quaternion, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not (math.isfinite(norm) and norm > 0.0):
        raise BodyStateError(
            f"quaternion must be 4 finite numbers, not all zero, got {quaternion}"
        )
    state = np.concatenate(
        [
            np.asarray(position, float),
            np.asarray(velocity, float),
            q / norm,
            np.asarray(rates, float),
        ]
    )
    if state.shape != (STATE_SIZE,) or not np.all(np.isfinite(state)):
        raise BodyStateError("position, velocity and rates must be 3 finite numbers each")
    return state


__all__ = [
    "POSITION",
    "QUATERNION",
    "RATES",
    "STATE_SIZE",
    "VELOCITY",
    "BodyStateError",
    "make_state",
]
