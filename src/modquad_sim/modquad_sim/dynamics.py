"""Rigid-body dynamics of a flight structure (paper eqs. simple_tran, simple_rota).

The whole docked structure is one rigid body of mass M and constant inertia J_S about its mass
centre (from :class:`modquad_common.structure.FlightStructure`). Module i at d_i (structure frame)
with actuator state (alpha_i, beta_i, T_i) produces, in the structure frame (DESIGN.md),

    F_i = [sin b, -sin a cos b, cos a cos b] T_i

and the body obeys, with R the rotation structure -> world and omega the body rates::

    M dv/dt   = R sum_i F_i + M g + f_ext,          g = (0, 0, -9.81) m/s^2 (world, ENU)
    J_S dw/dt = sum_i d_i x F_i - w x J_S w + tau_ext   (structure frame)
    dq/dt     = 1/2 q (x) (0, w)

where f_ext (world, N) and tau_ext (structure, N m) are the external disturbance of
:mod:`.disturbances` (zero unless set), held in :class:`RigidBodyConstants`.

Body state: the (13,) array of :mod:`modquad_common.body_state` (position, velocity, quaternion
(w, x, y, z) structure -> world, body rates). The derivative and the RK4 stages are written on
Python floats: for a 13-element state the per-call overhead of numpy would dominate; everything
per module is vectorised numpy in :func:`module_forces` / :func:`body_wrench` /
:func:`extended_wrenches`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY, module_forces
from modquad_common.structure import allocation_matrix, check_mass_properties, FlightStructure

from .errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]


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
        W^T of :func:`modquad_common.structure.allocation_matrix` (derived): stacked module forces
        (n * 3,) @ wrench_map = [force N; torque N m] in the structure frame.
    signed_wrench_map : float array (3 n, 6)
        ``wrench_map`` reordered component-major (all x, all y, all z rows) with the y rows
        negated (derived; used by :func:`extended_wrenches`).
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
        check_mass_properties(self.mass, inertia, SimSettingsError)
        if (
            positions.ndim != 2
            or positions.shape[1] != 3
            or max_thrusts.shape != (positions.shape[0],)
        ):
            raise SimSettingsError("positions must be (n, 3) and max_thrusts (n,)")
        wrench_map = allocation_matrix(positions).T
        # Component-major rows (all F_x, all -F_y, all F_z) for the extended layout of the
        # fast path, which builds -F_y = sin a cos b T (the sign is folded in here).
        signed = (wrench_map.reshape(-1, 3, 6) * np.array([1.0, -1.0, 1.0])[:, None]).transpose(
            1, 0, 2
        )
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
    def from_structure(cls, structure: FlightStructure) -> StructureBody:
        """The body of a :class:`FlightStructure` (reuses its positions, J_S and masses)."""
        return cls(
            structure.total_mass, structure.inertia, structure.positions, structure.max_thrusts
        )

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.positions.shape[0]


#: Rows of the extended actuator layout (5, n) of the fast path: a, b, a + pi/2, b + pi/2, T.
#: One sine call on rows 0..3 gives sin a, sin b, cos a, cos b; the lag is linear, so the shifted
#: rows evolve exactly like the angles when their command is shifted the same way.
EXTENDED_OFFSETS = np.array([0.0, 0.0, 0.5 * np.pi, 0.5 * np.pi, 0.0])
EXTENDED_OFFSETS.setflags(write=False)
# index arrays and the offset column built once: these conversions run every control period
_EXTENDED_ROWS = np.array([0, 1, 0, 1, 2])
_ACTUATOR_ROWS = np.array([0, 1, 4])
_OFFSET_COLUMN = EXTENDED_OFFSETS[:, None]


def to_extended(actuators: npt.ArrayLike) -> FloatArray:
    """Actuator states (..., n, 3) (tilt, twist, thrust) -> extended layout (..., 5, n)."""
    u = np.asarray(actuators, dtype=np.float64)
    return transposed_to_extended(np.swapaxes(u, -1, -2))


def transposed_to_extended(rows: FloatArray) -> FloatArray:
    """Actuator states in rows (..., 3, n) (tilt, twist, thrust) -> extended layout (..., 5, n)."""
    return rows[..., _EXTENDED_ROWS, :] + _OFFSET_COLUMN


def from_extended(extended: FloatArray) -> FloatArray:
    """Extended layout (..., 5, n) -> actuator states (..., n, 3) (angles not wrapped)."""
    return np.swapaxes(extended[..., _ACTUATOR_ROWS, :], -1, -2).copy()


def extended_actuator_rows(extended: FloatArray) -> FloatArray:
    """Extended layout (..., 5, n) -> actuator states in rows (..., 3, n) (tilt, twist, thrust;
    a new array, angles not wrapped).
    """
    return extended[..., _ACTUATOR_ROWS, :]


def extended_wrenches(stages: FloatArray, body: StructureBody) -> list[list[float]]:
    """Body wrenches (k lists of 6 floats: force N, torque N m, structure frame) of actuator
    states in the extended layout ``stages`` (k, 5, n) (see :data:`EXTENDED_OFFSETS`); angles
    may be unwrapped. The same as :func:`body_wrench` with a handful of contiguous numpy calls
    (the per-step hot path).
    """
    k, _, n = stages.shape
    sines = np.sin(stages[:, :4])  # rows sin a, sin b, cos a, cos b
    forces = np.empty((k, 3, n))
    # rows 0 and 2: (sin b, cos b) T; then rows 1 and 2: (sin a, cos a) cos b T (numpy
    # buffers the overlap of row 2), i.e. -F_y = sin a cos b T and F_z = cos a cos b T
    np.multiply(sines[:, 1::2], stages[:, 4:5], out=forces[:, 0::2])
    np.multiply(sines[:, 0::2], forces[:, 2:3], out=forces[:, 1:3])
    return (forces.reshape(k, 3 * n) @ body.signed_wrench_map).tolist()


def body_wrench(actuators: npt.ArrayLike, body: StructureBody) -> FloatArray:
    """Body wrench (..., 6) = [sum F_i (N); sum d_i x F_i (N m)], structure frame, about the mass
    centre, from actuator states (..., n, 3).
    """
    forces = module_forces(actuators)
    return forces.reshape(forces.shape[:-2] + (3 * body.n,)) @ body.wrench_map


@dataclass(frozen=True, eq=False)
class RigidBodyConstants:
    """Scalars of the derivative, unpacked once per structure (Python floats for speed).

    ``external_acceleration`` is f_ext / M (m/s^2, world, without gravity) and
    ``external_torque`` tau_ext (N m, structure frame): the disturbance held over a step.
    ``applied`` (derived) packs what the derivative adds: (f_ext / M - g z (world, m/s^2);
    tau_ext (N m)), one unpacking per stage in the hot path.
    """

    mass_inv: float
    gravity: float
    inertia: tuple[float, ...]  # row-major J_S, 9 floats
    inertia_inv: tuple[float, ...]  # row-major J_S^-1, 9 floats
    external_acceleration: tuple[float, float, float] = (0.0, 0.0, 0.0)
    external_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    applied: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ax, ay, az = (float(a) for a in self.external_acceleration)
        # 0.0 - g: x + (0 - g) rounds exactly as x - g, so a calm body integrates as before
        applied = (ax, ay, az - self.gravity, *(float(t) for t in self.external_torque))
        object.__setattr__(self, "applied", applied)

    @classmethod
    def from_body(cls, body: StructureBody, gravity: float = GRAVITY) -> RigidBodyConstants:
        """Constants of ``body`` under gravity of magnitude ``gravity`` m/s^2 along -z (world)."""
        return cls(
            1.0 / body.mass,
            float(gravity),
            tuple(body.inertia.ravel().tolist()),
            tuple(body.inertia_inv.ravel().tolist()),
        )


def _rates(
    qw: float,
    qx: float,
    qy: float,
    qz: float,
    wx: float,
    wy: float,
    wz: float,
    wrench: Sequence[float],
    c: RigidBodyConstants,
) -> tuple[float, ...]:
    """(a (3), dq/dt (4), dw/dt (3)) on Python floats: acceleration m/s^2 (world), quaternion
    rate, angular acceleration rad/s^2 (structure), for attitude q, rates w and a body wrench.
    """
    fx, fy, fz, tx, ty, tz = wrench
    # R(q) f for a not necessarily unit q (RK4 stages drift off the unit sphere by O(dt^2); the
    # 1/|q|^2 keeps the rotation exact so the scheme stays 4th order).
    k = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    ux = qy * fz - qz * fy + qw * fx
    uy = qz * fx - qx * fz + qw * fy
    uz = qx * fy - qy * fx + qw * fz
    m_inv = c.mass_inv
    # Euler's equation with constant J_S.
    j00, j01, j02, j10, j11, j12, j20, j21, j22 = c.inertia
    hx = j00 * wx + j01 * wy + j02 * wz
    hy = j10 * wx + j11 * wy + j12 * wz
    hz = j20 * wx + j21 * wy + j22 * wz
    ax, ay, az, ex, ey, ez = c.applied
    rx = tx + ex - (wy * hz - wz * hy)
    ry = ty + ey - (wz * hx - wx * hz)
    rz = tz + ez - (wx * hy - wy * hx)
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = c.inertia_inv
    return (
        (fx + k * (qy * uz - qz * uy)) * m_inv + ax,
        (fy + k * (qz * ux - qx * uz)) * m_inv + ay,
        (fz + k * (qx * uy - qy * ux)) * m_inv + az,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
        i00 * rx + i01 * ry + i02 * rz,
        i10 * rx + i11 * ry + i12 * rz,
        i20 * rx + i21 * ry + i22 * rz,
    )


def derivative(
    state: npt.ArrayLike, wrench: npt.ArrayLike, constants: RigidBodyConstants
) -> FloatArray:
    """Time derivative (13,) of a body state (13,) under a body wrench (6,) [force N; torque N m]
    in the structure frame (see the module docstring for the layout).
    """
    s = np.asarray(state, dtype=np.float64).tolist()
    qw, qx, qy, qz, wx, wy, wz = s[6:13]
    wrench_list = np.asarray(wrench, dtype=np.float64).tolist()
    rates = _rates(qw, qx, qy, qz, wx, wy, wz, wrench_list, constants)
    return np.array(s[3:6] + list(rates))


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
    quaternion is renormalised at the end.

    The acceleration depends on the attitude only, so RK4's position and velocity stages reduce
    exactly to p += dt v + dt^2/6 (a1 + a2 + a3), v += dt/6 (a1 + 2 a2 + 2 a3 + a4): the stages
    are formed for the 7 attitude and rate variables only (this is the per-step hot path).
    """
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = state
    h, c = 0.5 * dt, constants
    a1x, a1y, a1z, d1w, d1x, d1y, d1z, e1x, e1y, e1z = _rates(
        qw, qx, qy, qz, wx, wy, wz, wrench_start, c
    )
    a2x, a2y, a2z, d2w, d2x, d2y, d2z, e2x, e2y, e2z = _rates(
        qw + h * d1w,
        qx + h * d1x,
        qy + h * d1y,
        qz + h * d1z,
        wx + h * e1x,
        wy + h * e1y,
        wz + h * e1z,
        wrench_mid,
        c,
    )
    a3x, a3y, a3z, d3w, d3x, d3y, d3z, e3x, e3y, e3z = _rates(
        qw + h * d2w,
        qx + h * d2x,
        qy + h * d2y,
        qz + h * d2z,
        wx + h * e2x,
        wy + h * e2y,
        wz + h * e2z,
        wrench_mid,
        c,
    )
    a4x, a4y, a4z, d4w, d4x, d4y, d4z, e4x, e4y, e4z = _rates(
        qw + dt * d3w,
        qx + dt * d3x,
        qy + dt * d3y,
        qz + dt * d3z,
        wx + dt * e3x,
        wy + dt * e3y,
        wz + dt * e3z,
        wrench_end,
        c,
    )
    s6, p6 = dt / 6.0, dt * dt / 6.0
    qw += s6 * (d1w + 2.0 * (d2w + d3w) + d4w)
    qx += s6 * (d1x + 2.0 * (d2x + d3x) + d4x)
    qy += s6 * (d1y + 2.0 * (d2y + d3y) + d4y)
    qz += s6 * (d1z + 2.0 * (d2z + d3z) + d4z)
    scale = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return [
        px + dt * vx + p6 * (a1x + a2x + a3x),
        py + dt * vy + p6 * (a1y + a2y + a3y),
        pz + dt * vz + p6 * (a1z + a2z + a3z),
        vx + s6 * (a1x + 2.0 * (a2x + a3x) + a4x),
        vy + s6 * (a1y + 2.0 * (a2y + a3y) + a4y),
        vz + s6 * (a1z + 2.0 * (a2z + a3z) + a4z),
        qw * scale,
        qx * scale,
        qy * scale,
        qz * scale,
        wx + s6 * (e1x + 2.0 * (e2x + e3x) + e4x),
        wy + s6 * (e1y + 2.0 * (e2y + e3y) + e4y),
        wz + s6 * (e1z + 2.0 * (e2z + e3z) + e4z),
    ]


def ground_contact(
    state: list[float], wrench: Sequence[float], constants: RigidBodyConstants
) -> list[float]:
    """Keep the mass centre on or above z = 0 (edited in place and returned).

    The structure is a flat plate: contact is at the mass centre's height. Below the ground it
    is put back on it and loses its downward velocity; on the ground, while the world-z force of
    ``wrench`` (structure frame) plus the external force cannot lift the weight, it rests:
    velocity and body rates are zeroed (friction and the landing gear hold it, also against a
    lateral external force; the attitude is kept).
    """
    z = state[2]
    if z > 0.0:
        return state
    _, _, _, _, _, _, qw, qx, qy, qz, _, _, _ = state
    fx, fy, fz = wrench[0], wrench[1], wrench[2]
    # world z component of R f
    lift = (
        2.0 * (qx * qz - qw * qy) * fx
        + 2.0 * (qy * qz + qw * qx) * fy
        + (1.0 - 2.0 * (qx * qx + qy * qy)) * fz
    )
    state[2] = 0.0
    if lift * constants.mass_inv + constants.applied[2] <= 0.0:
        state[3:6] = [0.0, 0.0, 0.0]
        state[10:13] = [0.0, 0.0, 0.0]
    elif state[5] < 0.0:
        state[5] = 0.0
    return state
