"""Geometry and physics shared by planner, simulator and controller (numpy only, no rclpy).

Frames and conventions (DESIGN.md): the world frame is ENU (z up); the structure frame has its
origin at the mass centre, x/y in the docking plane, z up. Quaternions are ``(w, x, y, z)``
(scalar first) and rotate structure -> world; ROS messages use (x, y, z, w) and are converted
only at the ROS boundary. A module's actuator state is (tilt a rad, twist b rad, thrust T N).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Magnitude of the gravitational acceleration, m/s^2 (acting along world -z).
GRAVITY = 9.81


def skew(vector: npt.ArrayLike) -> FloatArray:
    """Skew-symmetric matrix [v]x with [v]x w = v x w; (..., 3) -> (..., 3, 3)."""
    v = np.asarray(vector, dtype=np.float64)
    zero = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([zero, -v[..., 2], v[..., 1]], axis=-1),
            np.stack([v[..., 2], zero, -v[..., 0]], axis=-1),
            np.stack([-v[..., 1], v[..., 0], zero], axis=-1),
        ],
        axis=-2,
    )


def wrap_angle(angle: npt.ArrayLike) -> FloatArray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def vee(matrix: FloatArray) -> FloatArray:
    """The vector (3,) of a skew-symmetric matrix (3, 3): the inverse of :func:`skew`."""
    return np.array([matrix[2, 1], matrix[0, 2], matrix[1, 0]])


def yaw_quaternion(yaw: float) -> FloatArray:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` rad about the world z axis."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def quaternion_to_rotation(q: npt.ArrayLike) -> FloatArray:
    """Rotation matrix (3, 3) of a quaternion (w, x, y, z) (normalised first):
    structure -> world.
    """
    # Python floats after one vector division: the same IEEE products as numpy scalars (the
    # matrix is bit-identical), without numpy's per-scalar overhead (it runs several times per
    # control period); a.dot(a) is what np.linalg.norm computes.
    a = np.asarray(q, dtype=np.float64)
    w, x, y, z = (a / math.sqrt(a.dot(a))).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Hamilton product a (x) b of quaternions in (w, x, y, z) order."""
    aw, ax, ay, az = np.asarray(a, dtype=float)
    bw, bx, by, bz = np.asarray(b, dtype=float)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def module_forces(actuators: npt.ArrayLike) -> FloatArray:
    """Module forces F (..., 3), N, structure frame, from actuator states (..., 3)
    (tilt a rad, twist b rad, thrust T N): F = [sin b, -sin a cos b, cos a cos b] T.

    The module force model of the paper; the simulator's dynamics and the controller's
    allocation (as the inverse of its inverse kinematics) both use this one function.
    """
    u = np.asarray(actuators, dtype=np.float64)
    sin = np.sin(u[..., :2])
    cos = np.cos(u[..., :2])
    thrust = u[..., 2]
    cos_b_thrust = cos[..., 1] * thrust
    return np.stack(
        [sin[..., 1] * thrust, -sin[..., 0] * cos_b_thrust, cos[..., 0] * cos_b_thrust], axis=-1
    )
