"""Reference trajectories: a pose setpoint and its analytic derivatives at any time.

Every trajectory is a frozen dataclass with ``sample(t) -> Reference``. The attitude of the
references here is given by ZYX Euler angles (yaw psi about world z, then pitch theta, then roll
phi: R = Rz(psi) Ry(theta) Rx(phi), structure -> world); the angular velocity and acceleration are
the exact derivatives of that parametrisation, expressed in the reference (desired structure)
frame, as the attitude controller needs them.

* :class:`Hover`: a fixed position and yaw.
* :class:`Circle`: a horizontal circle at constant speed and yaw.
* :class:`SixDof`: the paper's Fig. 6 kind of "challenging 6-DoF trajectory": a figure-eight in
  position with independent roll / pitch / yaw sinusoids of a few degrees; an over-actuated
  structure can follow the attitude independently of the translation.

Quaternions are (w, x, y, z), structure -> world, like the simulator core.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.geometry import quaternion_to_rotation

FloatArray = npt.NDArray[np.float64]


class TrajectoryError(ModquadError):
    """A trajectory parameter is out of its range (non-finite, non-positive period, ...)."""


@dataclass(frozen=True, eq=False)
class Reference:
    """A setpoint at one time.

    Attributes
    ----------
    position, velocity, acceleration : (3,) m, m/s, m/s^2, world frame.
    quaternion : (4,) attitude (w, x, y, z), reference structure frame -> world.
    angular_velocity : (3,) rad/s, reference frame.
    angular_acceleration : (3,) rad/s^2, reference frame (time derivative of the former).
    """

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    quaternion: FloatArray
    angular_velocity: FloatArray
    angular_acceleration: FloatArray

    @property
    def rotation(self) -> FloatArray:
        """Rotation matrix (3, 3) of :attr:`quaternion`, reference -> world."""
        return quaternion_to_rotation(self.quaternion)


class Trajectory(Protocol):
    """Anything with ``sample(t: float) -> Reference`` (t in s)."""

    def sample(self, t: float) -> Reference: ...


def euler_quaternion(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll), rad."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )


def euler_rates(
    angles: FloatArray, rates: FloatArray, accelerations: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Body angular velocity and acceleration (3,) of ZYX Euler angles.

    Parameters
    ----------
    angles, rates, accelerations : (3,) (roll, pitch, yaw) in rad, rad/s, rad/s^2.

    Returns
    -------
    (omega, omega_dot), rad/s and rad/s^2 in the rotated (body) frame:
    omega = [phi' - s_th psi', c_ph th' + s_ph c_th psi', -s_ph th' + c_ph c_th psi'].
    """
    ph, th, _ = angles
    dph, dth, dps = rates
    aph, ath, aps = accelerations
    sph, cph, sth, cth = math.sin(ph), math.cos(ph), math.sin(th), math.cos(th)
    omega = np.array([dph - sth * dps, cph * dth + sph * cth * dps, -sph * dth + cph * cth * dps])
    omega_dot = np.array(
        [
            aph - cth * dth * dps - sth * aps,
            -sph * dph * dth
            + cph * ath
            + (cph * dph * cth - sph * sth * dth) * dps
            + sph * cth * aps,
            -cph * dph * dth
            - sph * ath
            + (-sph * dph * cth - cph * sth * dth) * dps
            + cph * cth * aps,
        ]
    )
    return omega, omega_dot


def sinusoid(amplitude: float, omega: float, phase: float, t: float) -> tuple[float, float, float]:
    """(value, first, second derivative) of amplitude * sin(omega t + phase)."""
    s, c = math.sin(omega * t + phase), math.cos(omega * t + phase)
    return amplitude * s, amplitude * omega * c, -amplitude * omega * omega * s


def _check_finite(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        values = np.atleast_1d(np.asarray(value, dtype=np.float64))
        if not np.all(np.isfinite(values)):
            raise TrajectoryError(f"{type(owner).__name__}.{name} must be finite, got {value!r}")


def _vector3(owner: object, name: str) -> None:
    value = tuple(float(v) for v in np.asarray(getattr(owner, name), dtype=np.float64).ravel())
    if len(value) != 3:
        raise TrajectoryError(
            f"{type(owner).__name__}.{name} must be 3 numbers (m), got {getattr(owner, name)!r}"
        )
    object.__setattr__(owner, name, value)


def _reference(
    position: npt.ArrayLike,
    velocity: npt.ArrayLike,
    acceleration: npt.ArrayLike,
    angles: npt.ArrayLike,
    rates: npt.ArrayLike,
    accelerations: npt.ArrayLike,
) -> Reference:
    omega, omega_dot = euler_rates(
        np.asarray(angles), np.asarray(rates), np.asarray(accelerations)
    )
    return Reference(
        np.asarray(position, dtype=np.float64),
        np.asarray(velocity, dtype=np.float64),
        np.asarray(acceleration, dtype=np.float64),
        euler_quaternion(*np.asarray(angles, dtype=np.float64)),
        omega,
        omega_dot,
    )


@dataclass(frozen=True)
class Hover:
    """Hold ``position`` (m, world) at ``yaw`` (rad), level."""

    position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    yaw: float = 0.0

    def __post_init__(self) -> None:
        _vector3(self, "position")
        _check_finite(self, "position", "yaw")

    def sample(self, t: float) -> Reference:
        zero = np.zeros(3)
        return _reference(self.position, zero, zero, (0.0, 0.0, self.yaw), zero, zero)


@dataclass(frozen=True)
class Circle:
    """A horizontal circle of ``radius`` m about (center_x, center_y) at ``height`` m, one lap per
    ``period`` s counter-clockwise, level at constant ``yaw`` rad; at t = 0 at angle 0 (+x side).
    """

    radius: float = 1.0
    period: float = 10.0
    height: float = 1.0
    center: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0

    def __post_init__(self) -> None:
        center = tuple(float(v) for v in self.center)
        if len(center) != 2:
            raise TrajectoryError(f"Circle.center must be 2 numbers (m), got {self.center!r}")
        object.__setattr__(self, "center", center)
        _check_finite(self, "radius", "period", "height", "center", "yaw")
        if self.radius < 0 or self.period <= 0:
            raise TrajectoryError(
                f"Circle needs radius >= 0 m and period > 0 s, got {self.radius}, {self.period}"
            )

    def sample(self, t: float) -> Reference:
        w = 2.0 * math.pi / self.period
        x, vx, ax = sinusoid(self.radius, w, 0.5 * math.pi, t)  # r cos(w t)
        y, vy, ay = sinusoid(self.radius, w, 0.0, t)  # r sin(w t)
        zero = np.zeros(3)
        return _reference(
            (self.center[0] + x, self.center[1] + y, self.height),
            (vx, vy, 0.0),
            (ax, ay, 0.0),
            (0.0, 0.0, self.yaw),
            zero,
            zero,
        )


@dataclass(frozen=True)
class SixDof:
    """A figure-eight in position with independent attitude sinusoids (paper Fig. 6 kind).

    position = center + (a sin(w t), (b / 2) sin(2 w t), c sin(w t)), w = 2 pi / period, so the
    eight starts at the centre; roll, pitch and yaw are amplitude * sin(2 pi t / period_k) with
    their own periods, so the attitude is not tied to the translation as on a quadrotor.

    Attributes
    ----------
    center : (3,) m, world.
    size : (3,) (a, b, c) m: x half-width, y width of the eight, z swing.
    period : s of one figure-eight.
    roll_amplitude, pitch_amplitude, yaw_amplitude : rad (defaults 5, 5, 10 degrees).
    roll_period, pitch_period, yaw_period : s.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    size: tuple[float, float, float] = (1.0, 1.0, 0.2)
    period: float = 12.0
    roll_amplitude: float = math.radians(5.0)
    pitch_amplitude: float = math.radians(5.0)
    yaw_amplitude: float = math.radians(10.0)
    roll_period: float = 4.0
    pitch_period: float = 5.0
    yaw_period: float = 6.0
    _omegas: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _vector3(self, "center")
        _vector3(self, "size")
        names = (
            "period",
            "roll_amplitude",
            "pitch_amplitude",
            "yaw_amplitude",
            "roll_period",
            "pitch_period",
            "yaw_period",
        )
        _check_finite(self, "center", "size", *names)
        periods = (self.period, self.roll_period, self.pitch_period, self.yaw_period)
        if min(periods) <= 0:
            raise TrajectoryError(f"SixDof periods must be > 0 s, got {periods}")
        if max(abs(self.roll_amplitude), abs(self.pitch_amplitude)) >= 0.5 * math.pi:
            raise TrajectoryError("SixDof roll and pitch amplitudes must be below pi/2 rad")
        object.__setattr__(self, "_omegas", tuple(2.0 * math.pi / p for p in periods))

    def sample(self, t: float) -> Reference:
        w, wr, wp, wy = self._omegas
        a, b, c = self.size
        x, y, z = (
            sinusoid(a, w, 0.0, t),
            sinusoid(0.5 * b, 2.0 * w, 0.0, t),
            sinusoid(c, w, 0.0, t),
        )
        roll = sinusoid(self.roll_amplitude, wr, 0.0, t)
        pitch = sinusoid(self.pitch_amplitude, wp, 0.0, t)
        yaw = sinusoid(self.yaw_amplitude, wy, 0.0, t)
        position = np.array(self.center) + np.array([x[0], y[0], z[0]])
        return _reference(
            position,
            (x[1], y[1], z[1]),
            (x[2], y[2], z[2]),
            (roll[0], pitch[0], yaw[0]),
            (roll[1], pitch[1], yaw[1]),
            (roll[2], pitch[2], yaw[2]),
        )


#: Names of the built-in trajectories (CLI and node parameter ``trajectory``).
TRAJECTORY_NAMES = ("hover", "circle", "six_dof")


def make_trajectory(
    name: str,
    height: float = 1.0,
    attitude_amplitude: tuple[float, float, float] | None = None,
    attitude_period: tuple[float, float, float] | None = None,
) -> Trajectory:
    """A default trajectory by name (one of :data:`TRAJECTORY_NAMES`) at ``height`` m;
    ``attitude_amplitude`` (roll, pitch, yaw rad) and ``attitude_period`` (s) set the attitude
    sinusoids of ``six_dof`` (None: its defaults) and are refused for the others.
    """
    if name not in TRAJECTORY_NAMES:
        raise TrajectoryError(
            f"unknown trajectory {name!r}; choose one of {', '.join(TRAJECTORY_NAMES)}"
        )
    if name != "six_dof" and (attitude_amplitude is not None or attitude_period is not None):
        raise TrajectoryError(
            f"attitude amplitudes and periods are those of six_dof, not of {name!r}"
        )
    if name == "hover":
        return Hover((0.0, 0.0, height))
    if name == "circle":
        return Circle(height=height)
    for given in (attitude_amplitude, attitude_period):
        if given is not None and len(given) != 3:
            raise TrajectoryError(f"attitude settings need roll, pitch, yaw: got {given!r}")
    default = SixDof(center=(0.0, 0.0, height))
    roll, pitch, yaw = (
        (default.roll_amplitude, default.pitch_amplitude, default.yaw_amplitude)
        if attitude_amplitude is None
        else (float(v) for v in attitude_amplitude)
    )
    roll_period, pitch_period, yaw_period = (
        (default.roll_period, default.pitch_period, default.yaw_period)
        if attitude_period is None
        else (float(v) for v in attitude_period)
    )
    return SixDof(
        center=(0.0, 0.0, height),
        roll_amplitude=roll,
        pitch_amplitude=pitch,
        yaw_amplitude=yaw,
        roll_period=roll_period,
        pitch_period=pitch_period,
        yaw_period=yaw_period,
    )


__all__ = [
    "Circle",
    "Hover",
    "Reference",
    "SixDof",
    "TRAJECTORY_NAMES",
    "Trajectory",
    "TrajectoryError",
    "euler_quaternion",
    "euler_rates",
    "make_trajectory",
]
