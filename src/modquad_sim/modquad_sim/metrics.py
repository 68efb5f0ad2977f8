"""Tracking metrics of a flight from sampled arrays (pure numpy; shared by the bag inspector and
the closed-loop runner).

The figures are those of the paper's Table I: position RMS error (m), attitude RMS error (rad,
the geodesic angle between the actual and the reference attitude) and the thrust energy index
sum_k ||T_k||^2 (N^2, summed over the samples k, T_k the vector of the n module thrusts), plus
the largest thrust fraction max T_i / T_max,i, the duration and the sample rate.

Times are integer nanoseconds (message stamps). Reference and state are aligned by stamp with a
zero-order hold: a state sample at t is compared with the latest reference stamped <= t (the
setpoint that was current then), and is left out when there is none or it is older than
``max_age``. Quaternions may be in either component order ((x, y, z, w) of geometry_msgs or
(w, x, y, z) of the simulator core): the geodesic angle depends only on their dot product, so
any order works as long as state and reference use the same one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.stamps import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A thrust at or above this fraction of its module's max_thrust counts as saturated.
SATURATION_FRACTION = 1.0 - 1e-9


class MetricsError(ModquadError):
    """Inputs of a metric are unusable.

    Wrong shapes, non-finite values, unsorted stamps, no samples.
    """


@dataclass(frozen=True)
class TimeBase:
    """Duration and mean sample rate of a series of stamps.

    Attributes
    ----------
    samples : number of stamps.
    duration : last minus first stamp, s (0 for one sample).
    sample_rate : (samples - 1) / duration, Hz (0 when the duration is 0).
    """

    samples: int
    duration: float
    sample_rate: float


@dataclass(frozen=True)
class TrackingMetrics:
    """Pose tracking errors over the aligned samples.

    Attributes
    ----------
    time : time base of the state samples that were compared.
    position_rms : sqrt(mean ||p - p_ref||^2), m.
    position_max : max ||p - p_ref||, m.
    attitude_rms : sqrt(mean angle^2), rad (angle = geodesic angle between q and q_ref).
    attitude_max : max angle, rad.
    unmatched : state samples left out (no current reference at their stamp).
    """

    time: TimeBase
    position_rms: float
    position_max: float
    attitude_rms: float
    attitude_max: float
    unmatched: int


@dataclass(frozen=True)
class ThrustMetrics:
    """Actuator effort over samples of the n module thrusts.

    Attributes
    ----------
    time : time base of the samples.
    energy_index : sum over samples of ||T||^2, N^2 (the paper's Table I figure).
    mean_squared_thrust : energy_index / samples, N^2.
    max_fraction : max over samples and modules of T_i / max_thrust_i (nan without max thrusts).
    saturated_samples : samples in which some module is at its max thrust (0 without max thrusts).
    """

    time: TimeBase
    energy_index: float
    mean_squared_thrust: float
    max_fraction: float
    saturated_samples: int


def _stamps(stamps: npt.ArrayLike, name: str) -> IntArray:
    t = np.asarray(stamps)
    if t.ndim != 1 or t.size == 0:
        raise MetricsError(
            f"{name} must be a non-empty 1-D array of ns stamps, got shape {t.shape}"
        )
    if not np.issubdtype(t.dtype, np.integer):
        raise MetricsError(f"{name} must hold integer ns stamps, got dtype {t.dtype}")
    t = t.astype(np.int64)
    if np.any(np.diff(t) < 0):
        raise MetricsError(f"{name} must be sorted by time (non-decreasing)")
    return t


def _values(values: npt.ArrayLike, rows: int, width: int | None, name: str) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or v.shape[0] != rows or (width is not None and v.shape[1] != width):
        wanted = f"({rows}, {width if width is not None else 'n'})"
        raise MetricsError(f"{name} must have shape {wanted}, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise MetricsError(f"{name} contains NaN or inf")
    return v


def time_base(stamps: npt.ArrayLike) -> TimeBase:
    """Duration (s) and mean sample rate (Hz) of sorted ns stamps (N,)."""
    t = _stamps(stamps, "stamps")
    duration = (int(t[-1]) - int(t[0])) / NS_PER_S
    rate = (t.size - 1) / duration if duration > 0 else 0.0
    return TimeBase(int(t.size), duration, rate)


def quaternion_angle(q: npt.ArrayLike, q_ref: npt.ArrayLike) -> FloatArray:
    """Geodesic angle, rad in [0, pi], of the rotation between attitudes ``q`` and ``q_ref``.

    Parameters
    ----------
    q, q_ref : (..., 4) quaternions in one and the same component order (normalised here; q and
        -q are the same attitude).

    Notes
    -----
    For unit quaternions with s = sign(q . q_ref), angle = 4 atan2(|q - s q_ref|, |q + s q_ref|):
    exact to rounding for small angles, unlike 2 acos(|q . q_ref|).
    """
    a = np.asarray(q, dtype=np.float64)
    b = np.asarray(q_ref, dtype=np.float64)
    if a.shape[-1:] != (4,) or b.shape[-1:] != (4,):
        raise MetricsError(f"quaternions must have a last axis of 4, got {a.shape} and {b.shape}")
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    if not (
        np.all(np.isfinite(na)) and np.all(np.isfinite(nb)) and np.all(na > 0) and np.all(nb > 0)
    ):
        raise MetricsError("quaternions must be finite and non-zero")
    a, b = a / na, b / nb
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    b = sign * b
    return 4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def align_hold(
    stamps: npt.ArrayLike, reference_stamps: npt.ArrayLike, max_age: float | None = None
) -> IntArray:
    """Index of the reference current at each stamp (zero-order hold), -1 where there is none.

    Parameters
    ----------
    stamps : (N,) sorted ns stamps of the state samples.
    reference_stamps : (M,) sorted ns stamps of the reference samples.
    max_age : s; a reference older than this at a state stamp does not count (None: no limit).

    Returns
    -------
    (N,) int64: the index of the latest reference stamped <= the state stamp, or -1.
    """
    t = _stamps(stamps, "stamps")
    r = _stamps(reference_stamps, "reference stamps")
    index = np.searchsorted(r, t, side="right") - 1
    if max_age is not None:
        if not max_age >= 0:
            raise MetricsError(f"max_age must be >= 0 s, got {max_age}")
        age = t - r[np.maximum(index, 0)]
        index = np.where(age > round(max_age * NS_PER_S), -1, index)
    return index.astype(np.int64)


def tracking_errors(
    stamps: npt.ArrayLike,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    reference_stamps: npt.ArrayLike,
    reference_positions: npt.ArrayLike,
    reference_quaternions: npt.ArrayLike,
    max_age: float | None = None,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Per-sample pose errors of a state series against a reference series aligned by stamp.

    Parameters
    ----------
    stamps : (N,) sorted ns stamps of the state.
    positions : (N, 3) positions, m, world frame.
    quaternions : (N, 4) attitudes (same component order as the reference).
    reference_stamps : (M,) sorted ns stamps of the setpoints.
    reference_positions : (M, 3) setpoint positions, m, world frame.
    reference_quaternions : (M, 4) setpoint attitudes.
    max_age : s, see :func:`align_hold`.

    Returns
    -------
    (matched, position_error, attitude_error): indices (K,) of the state samples that have a
    current reference, ||p - p_ref|| (K,) m and the geodesic angle (K,) rad at those samples.
    """
    t = _stamps(stamps, "stamps")
    p = _values(positions, t.size, 3, "positions")
    q = _values(quaternions, t.size, 4, "quaternions")
    r = _stamps(reference_stamps, "reference stamps")
    rp = _values(reference_positions, r.size, 3, "reference positions")
    rq = _values(reference_quaternions, r.size, 4, "reference quaternions")
    index = align_hold(t, r, max_age)
    matched = np.flatnonzero(index >= 0)
    ref = index[matched]
    position_error = np.linalg.norm(p[matched] - rp[ref], axis=1)
    attitude_error = quaternion_angle(q[matched], rq[ref])
    return matched.astype(np.int64), position_error, attitude_error


def tracking_metrics(
    stamps: npt.ArrayLike,
    positions: npt.ArrayLike,
    quaternions: npt.ArrayLike,
    reference_stamps: npt.ArrayLike,
    reference_positions: npt.ArrayLike,
    reference_quaternions: npt.ArrayLike,
    max_age: float | None = None,
) -> TrackingMetrics:
    """RMS and max pose errors of a state series against a reference (arguments as
    :func:`tracking_errors`). Raises :class:`MetricsError` when no state sample has a current
    reference.
    """
    t = _stamps(stamps, "stamps")
    matched, position_error, attitude_error = tracking_errors(
        t,
        positions,
        quaternions,
        reference_stamps,
        reference_positions,
        reference_quaternions,
        max_age,
    )
    if matched.size == 0:
        raise MetricsError(
            "no state sample has a current reference (the streams do not overlap in time)"
        )
    return TrackingMetrics(
        time=time_base(t[matched]),
        position_rms=float(np.sqrt(np.mean(position_error**2))),
        position_max=float(position_error.max()),
        attitude_rms=float(np.sqrt(np.mean(attitude_error**2))),
        attitude_max=float(attitude_error.max()),
        unmatched=int(t.size - matched.size),
    )


def thrust_metrics(
    stamps: npt.ArrayLike, thrusts: npt.ArrayLike, max_thrusts: npt.ArrayLike | None = None
) -> ThrustMetrics:
    """Thrust energy index and saturation of samples of the module thrusts.

    Parameters
    ----------
    stamps : (N,) sorted ns stamps.
    thrusts : (N, n) module thrusts T_i, N (one row per sample, structure order).
    max_thrusts : (n,) max_thrust of each module, N (> 0), or None (no saturation figures).
    """
    t = _stamps(stamps, "stamps")
    thrust = _values(thrusts, t.size, None, "thrusts")
    if max_thrusts is None:
        max_fraction, saturated = float("nan"), 0
    else:
        limit = np.asarray(max_thrusts, dtype=np.float64)
        if (
            limit.shape != (thrust.shape[1],)
            or not np.all(np.isfinite(limit))
            or not np.all(limit > 0)
        ):
            raise MetricsError(
                f"max_thrusts must be {thrust.shape[1]} finite values > 0 N, got {limit.shape}"
            )
        fraction = thrust / limit
        max_fraction = float(fraction.max()) if fraction.size else 0.0
        saturated = int(np.count_nonzero(np.any(fraction >= SATURATION_FRACTION, axis=1)))
    energy = float(np.sum(thrust**2))
    return ThrustMetrics(
        time=time_base(t),
        energy_index=energy,
        mean_squared_thrust=energy / t.size,
        max_fraction=max_fraction,
        saturated_samples=saturated,
    )


__all__ = [
    "MetricsError",
    "ThrustMetrics",
    "TimeBase",
    "TrackingMetrics",
    "align_hold",
    "quaternion_angle",
    "thrust_metrics",
    "time_base",
    "tracking_errors",
    "tracking_metrics",
]
