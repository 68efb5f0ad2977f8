"""Measurement model: Gaussian noise on position, velocity, attitude and body rates.

The paper's Simscape model includes "measurement noise" without figures; the defaults are those
of a motion-capture (position, attitude) + IMU (rates) + filtered-velocity setup as used for
indoor modular-quadcopter flights. All noise is drawn from a caller-owned numpy Generator, so a
seeded run is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from .errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]

#: Position std, m: motion capture on a multi-metre structure (marker jitter + calibration) ~5 mm.
DEFAULT_POSITION_STD = 0.005
#: Velocity std, m/s: finite-differenced and filtered motion-capture position at 100 Hz.
DEFAULT_VELOCITY_STD = 0.02
#: Attitude std, rad (per axis of a small rotation): ~0.3 deg, motion capture over a wide body.
DEFAULT_ATTITUDE_STD = 0.005
#: Body-rate std, rad/s: MEMS gyro white noise plus rotor vibration after the autopilot's filter.
DEFAULT_RATE_STD = 0.01
# Largest plausible stds (the simulator models a world that can be flown in, issue 16): beyond
# these the noise models no sensor a structure is flown with.
#: m: an uncorrected GNSS fix (no RTK); motion capture is 200 times better.
MAX_POSITION_STD = 1.0
#: m/s: a poor velocity estimate (GNSS Doppler ~0.1 m/s).
MAX_VELOCITY_STD = 0.5
#: rad (5.7 deg per axis): far worse than any flight attitude estimator (~0.01 rad).
MAX_ATTITUDE_STD = 0.1
#: rad/s: a gyro with unfiltered rotor vibration.
MAX_RATE_STD = 0.5
#: NoiseParams field -> its largest plausible std.
MAX_STDS = {
    "position_std": MAX_POSITION_STD,
    "velocity_std": MAX_VELOCITY_STD,
    "attitude_std": MAX_ATTITUDE_STD,
    "rate_std": MAX_RATE_STD,
}


@dataclass(frozen=True)
class NoiseParams:
    """Standard deviations of the measurement noise (0 = exact; at most :data:`MAX_STDS`).

    Attributes
    ----------
    position_std : float, m (world frame, per axis)
    velocity_std : float, m/s (per axis, added in the world frame)
    attitude_std : float, rad (per axis of a small rotation in the structure frame)
    rate_std : float, rad/s (per axis, structure frame)
    """

    position_std: float = DEFAULT_POSITION_STD
    velocity_std: float = DEFAULT_VELOCITY_STD
    attitude_std: float = DEFAULT_ATTITUDE_STD
    rate_std: float = DEFAULT_RATE_STD

    def __post_init__(self) -> None:
        for name, largest in MAX_STDS.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= largest):
                raise SimSettingsError(
                    f"{name} must be finite and in [0, {largest:g}], got {value}"
                )


def measure(state: npt.ArrayLike, noise: NoiseParams, rng: np.random.Generator) -> FloatArray:
    """A noisy measurement of a body state (13,) (layout of :mod:`.dynamics`).

    Position, velocity and rates get additive white Gaussian noise; the attitude is rotated by a
    random small rotation ``q_meas = q (x) exp(delta / 2)`` with delta ~ N(0, attitude_std^2 I) in
    the structure frame, so the measured quaternion stays unit. Exactly 12 normal draws per call.
    """
    # Python floats: the same IEEE operations as numpy's per element, without its per-call
    # overhead on 3-vectors (this runs once per control period)
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = np.asarray(
        state, dtype=np.float64
    ).tolist()
    draws = rng.standard_normal(12)
    d = draws.tolist()
    ps, vs, rs = noise.position_std, noise.velocity_std, noise.rate_std
    delta = noise.attitude_std * draws[6:9]
    angle = math.sqrt(delta.dot(delta))  # what np.linalg.norm computes, bit for bit
    if angle > 0.0:
        # q (x) dq with dq = (cos(angle / 2), sin(angle / 2) delta / angle)
        half_sin = math.sin(0.5 * angle)
        bw = math.cos(0.5 * angle)
        bx, by, bz = (half_sin * (v / angle) for v in delta.tolist())
        qw, qx, qy, qz = (
            qw * bw - qx * bx - qy * by - qz * bz,
            qw * bx + qx * bw + qy * bz - qz * by,
            qw * by - qx * bz + qy * bw + qz * bx,
            qw * bz + qx * by - qy * bx + qz * bw,
        )
    return np.array(
        [
            px + ps * d[0],
            py + ps * d[1],
            pz + ps * d[2],
            vx + vs * d[3],
            vy + vs * d[4],
            vz + vs * d[5],
            qw,
            qx,
            qy,
            qz,
            wx + rs * d[9],
            wy + rs * d[10],
            wz + rs * d[11],
        ]
    )
