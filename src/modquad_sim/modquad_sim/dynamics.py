"""Rigid-body dynamics of a flight structure (paper eqs. simple_tran, simple_rota).

The whole docked structure is one rigid body of mass M and constant inertia J_S about its mass
centre (from :class:`modquad_opt.structure.FlightStructure`). Module i at d_i (structure frame)
with actuator state (alpha_i, beta_i, T_i) produces, in the structure frame (DESIGN.md),

    F_i = [sin b, -sin a cos b, cos a cos b] T_i

and the body obeys, with R the rotation structure -> world and omega the body rates::

    M dv/dt   = R sum_i F_i + M g,            g = (0, 0, -9.81) m/s^2 (world, ENU)
    J_S dw/dt = sum_i d_i x F_i - w x J_S w   (structure frame)
    dq/dt     = 1/2 q (x) (0, w)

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
boundary.) The derivative and the RK4 stages are written on Python floats: for a 13-element state
the per-call overhead of numpy would dominate; everything per module is vectorised numpy in
:func:`module_forces` / :func:`body_wrench`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import numpy.typing as npt

from modquad_opt.fitness import GRAVITY
from modquad_opt.structure import FlightStructure, allocation_matrix

from .errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]

STATE_SIZE = 13
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
QUATERNION = slice(6, 10)
RATES = slice(10, 13)


def make_state(
    position: Sequence[float] = (0.0, 0.0, 0.0),
    velocity: Sequence[float] = (0.0, 0.0, 0.0),
    quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    rates: Sequence[float] = (0.0, 0.0, 0.0),
) -> FloatArray:
    """A body state (13,): position m (world), velocity m/s (world), quaternion (w, x, y, z)
    structure -> world (normalised here), body rates rad/s (structure frame)."""
    q = np.asarray(quaternion, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not (math.isfinite(norm) and norm > 0.0):
        raise SimSettingsError(f"quaternion must be 4 finite numbers, not all zero, got {quaternion}")
    state = np.concatenate([np.asarray(position, float), np.asarray(velocity, float), q / norm, np.asarray(rates, float)])
    if state.shape != (STATE_SIZE,) or not np.all(np.isfinite(state)):
        raise SimSettingsError("position, velocity and rates must be 3 finite numbers each")
    return state


def yaw_quaternion(yaw: float) -> FloatArray:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` rad about the world z axis."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def quaternion_to_rotation(q: npt.ArrayLike) -> FloatArray:
    """Rotation matrix (3, 3) of a quaternion (w, x, y, z) (normalised first): structure -> world."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True, eq=False)
class StructureBody:
    """Mass properties and geometry of a structure as the dynamics need them.

    Attributes
    ----------
    mass : float
        M, kg.
    inertia : float array (3, 3)
        J_S about the mass centre, structure frame, kg m^2.
    positions : float array (n, 3)
        d_i, m, structure frame, mass-centre origin.
    max_thrusts : float array (n,)
        N.
    inertia_inv : float array (3, 3)
        J_S^-1 (derived).
    wrench_map : float array (3 n, 6)
        W^T of :func:`modquad_opt.structure.allocation_matrix` (derived): stacked module forces
        (n * 3,) @ wrench_map = [force N; torque N m] in the structure frame.
    signed_wrench_map : float array (3 n, 6)
        ``wrench_map`` with the rows of the y forces negated (derived; used by the fast step).
    """

    mass: float
    inertia: FloatArray
    positions: FloatArray
    max_thrusts: FloatArray
    inertia_inv: FloatArray = field(init=False, repr=False)
    wrench_map: FloatArray = field(init=False, repr=False)
    signed_wrench_map: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        inertia = np.array(self.inertia, dtype=np.float64)
        positions = np.array(self.positions, dtype=np.float64)
        max_thrusts = np.array(self.max_thrusts, dtype=np.float64)
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise SimSettingsError(f"mass must be finite and > 0 kg, got {self.mass}")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
            raise SimSettingsError("inertia must be a finite symmetric 3 x 3 matrix")
        if np.linalg.eigvalsh(inertia).min() <= 0:
            raise SimSettingsError("inertia must be positive definite")
        if positions.ndim != 2 or positions.shape[1] != 3 or max_thrusts.shape != (positions.shape[0],):
            raise SimSettingsError("positions must be (n, 3) and max_thrusts (n,)")
        wrench_map = allocation_matrix(positions).T
        # Same map with the y-force rows negated: the fast path builds -F_y (= sin a cos b T).
        signed = wrench_map.reshape(-1, 3, 6) * np.array([1.0, -1.0, 1.0])[:, None]
        values = {
            "inertia": inertia,
            "positions": positions,
            "max_thrusts": max_thrusts,
            "inertia_inv": np.linalg.inv(inertia),
            "wrench_map": np.ascontiguousarray(wrench_map),
            "signed_wrench_map": np.ascontiguousarray(signed.reshape(-1, 6)),
        }
        for name, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "mass", float(self.mass))

    @classmethod
    def from_structure(cls, structure: FlightStructure) -> "StructureBody":
        """The body of a :class:`FlightStructure` (reuses its positions, J_S and masses)."""
        return cls(structure.total_mass, structure.inertia, structure.positions, structure.max_thrusts)

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.positions.shape[0]


def module_forces(actuators: npt.ArrayLike) -> FloatArray:
    """Module forces F_i (..., n, 3), N, structure frame, from actuator states (..., n, 3)
    (tilt a rad, twist b rad, thrust T N): F_i = [sin b, -sin a cos b, cos a cos b] T."""
    u = np.asarray(actuators, dtype=np.float64)
    sin = np.sin(u[..., :2])
    cos = np.cos(u[..., :2])
    thrust = u[..., 2]
    cos_b_thrust = cos[..., 1] * thrust
    return np.stack([sin[..., 1] * thrust, -sin[..., 0] * cos_b_thrust, cos[..., 0] * cos_b_thrust], axis=-1)


def stage_wrenches(stages: FloatArray, body: StructureBody) -> list[list[float]]:
    """Body wrenches (k lists of 6 floats) of actuator states ``stages`` (k, n, 3).

    The same as :func:`body_wrench` with fewer numpy calls (the per-step hot path): the angles may
    be unwrapped, and the sign of F_y is folded into ``body.signed_wrench_map``.
    """
    sin = np.sin(stages[..., :2])
    cos = np.cos(stages[..., :2])
    thrust = stages[..., 2]
    forces = np.empty(stages.shape)
    cos_b_thrust = np.multiply(cos[..., 1], thrust, out=forces[..., 2])
    np.multiply(sin[..., 0], cos_b_thrust, out=forces[..., 1])
    np.multiply(cos[..., 0], cos_b_thrust, out=forces[..., 2])
    np.multiply(sin[..., 1], thrust, out=forces[..., 0])
    return (forces.reshape(stages.shape[0], -1) @ body.signed_wrench_map).tolist()


def body_wrench(actuators: npt.ArrayLike, body: StructureBody) -> FloatArray:
    """Body wrench (..., 6) = [sum F_i (N); sum d_i x F_i (N m)], structure frame, about the mass
    centre, from actuator states (..., n, 3)."""
    forces = module_forces(actuators)
    return forces.reshape(forces.shape[:-2] + (3 * body.n,)) @ body.wrench_map


@dataclass(frozen=True, eq=False)
class RigidBodyConstants:
    """Scalars of the derivative, unpacked once per structure (Python floats for speed)."""

    mass_inv: float
    gravity: float
    inertia: tuple[float, ...]  # row-major J_S, 9 floats
    inertia_inv: tuple[float, ...]  # row-major J_S^-1, 9 floats

    @classmethod
    def from_body(cls, body: StructureBody, gravity: float = GRAVITY) -> "RigidBodyConstants":
        """Constants of ``body`` under gravity of magnitude ``gravity`` m/s^2 along -z (world)."""
        return cls(
            1.0 / body.mass, float(gravity), tuple(body.inertia.ravel().tolist()), tuple(body.inertia_inv.ravel().tolist())
        )


def _derivative(s: Sequence[float], wrench: Sequence[float], c: RigidBodyConstants) -> list[float]:
    """d state / dt on Python floats; ``s`` (13,), ``wrench`` (6,) structure frame."""
    _, _, _, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = s
    fx, fy, fz, tx, ty, tz = wrench
    # R(q) f for a not necessarily unit q (RK4 stages drift off the unit sphere by O(dt^2); the
    # 1/|q|^2 keeps the rotation exact so the scheme stays 4th order).
    k = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    ux = qy * fz - qz * fy + qw * fx
    uy = qz * fx - qx * fz + qw * fy
    uz = qx * fy - qy * fx + qw * fz
    m_inv = c.mass_inv
    ax = (fx + k * (qy * uz - qz * uy)) * m_inv
    ay = (fy + k * (qz * ux - qx * uz)) * m_inv
    az = (fz + k * (qx * uy - qy * ux)) * m_inv - c.gravity
    # Euler's equation with constant J_S.
    j00, j01, j02, j10, j11, j12, j20, j21, j22 = c.inertia
    hx = j00 * wx + j01 * wy + j02 * wz
    hy = j10 * wx + j11 * wy + j12 * wz
    hz = j20 * wx + j21 * wy + j22 * wz
    rx = tx - (wy * hz - wz * hy)
    ry = ty - (wz * hx - wx * hz)
    rz = tz - (wx * hy - wy * hx)
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = c.inertia_inv
    return [
        vx,
        vy,
        vz,
        ax,
        ay,
        az,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
        i00 * rx + i01 * ry + i02 * rz,
        i10 * rx + i11 * ry + i12 * rz,
        i20 * rx + i21 * ry + i22 * rz,
    ]


def derivative(state: npt.ArrayLike, wrench: npt.ArrayLike, constants: RigidBodyConstants) -> FloatArray:
    """Time derivative (13,) of a body state (13,) under a body wrench (6,) [force N; torque N m]
    in the structure frame (see the module docstring for the layout)."""
    return np.array(_derivative(np.asarray(state, float).tolist(), np.asarray(wrench, float).tolist(), constants))


def rk4_body(
    state: Sequence[float],
    wrench_start: Sequence[float],
    wrench_mid: Sequence[float],
    wrench_end: Sequence[float],
    dt: float,
    constants: RigidBodyConstants,
) -> list[float]:
    """One classical RK4 step of the body (13 Python floats) over ``dt`` s, with the wrench at the
    start, middle and end of the step (the inputs' exact values at the stage times); the
    quaternion is renormalised at the end."""
    half = 0.5 * dt
    k1 = _derivative(state, wrench_start, constants)
    k2 = _derivative([a + half * b for a, b in zip(state, k1)], wrench_mid, constants)
    k3 = _derivative([a + half * b for a, b in zip(state, k2)], wrench_mid, constants)
    k4 = _derivative([a + dt * b for a, b in zip(state, k3)], wrench_end, constants)
    sixth = dt / 6.0
    out = [a + sixth * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(state, k1, k2, k3, k4)]
    qw, qx, qy, qz = out[6:10]
    scale = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    out[6:10] = [qw * scale, qx * scale, qy * scale, qz * scale]
    return out


def ground_contact(state: list[float], wrench: Sequence[float], constants: RigidBodyConstants) -> list[float]:
    """Keep the mass centre on or above z = 0 (edited in place and returned).

    The structure is a flat plate: contact is at the mass centre's height. Below the ground it
    is put back on it and loses its downward velocity; on the ground, while the world-z force of
    ``wrench`` (structure frame) cannot lift the weight, it rests: velocity and body rates are
    zeroed (friction and the landing gear hold it; the attitude is kept).
    """
    z = state[2]
    if z > 0.0:
        return state
    _, _, _, _, _, _, qw, qx, qy, qz, _, _, _ = state
    fx, fy, fz = wrench[0], wrench[1], wrench[2]
    # world z component of R f
    lift = 2.0 * (qx * qz - qw * qy) * fx + 2.0 * (qy * qz + qw * qx) * fy + (1.0 - 2.0 * (qx * qx + qy * qy)) * fz
    state[2] = 0.0
    if lift * constants.mass_inv <= constants.gravity:
        state[3:6] = [0.0, 0.0, 0.0]
        state[10:13] = [0.0, 0.0, 0.0]
    elif state[5] < 0.0:
        state[5] = 0.0
    return state
