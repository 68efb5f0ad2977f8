"""Per-flight figures of the paper's Table I, from the sampled arrays of a closed-loop run.

Definitions (fixed before any result was looked at; ``docs/results.md`` repeats them):

* thrust energy, per-sample sum: E = sum_k sum_i T_i,k^2 (N^2) over the control samples k at the
  sample rate f (Hz) of the run -- the paper's index; it grows with f.
* thrust energy, time integral: E / f = sum_k (sum_i T_i,k^2) dt (N^2 s), rate-free.
* hover part, per sample: h_k = ||pinv(W)_F (R_k^T M g z)||^2, the minimum-norm energy of the
  wrench [R_k^T M g z; 0] that compensates gravity in the structure frame at the flown attitude
  R_k (true state), W the (6, 3n) allocation matrix and pinv(W)_F its force columns. The rest
  is E - sum_k h_k: the energy of tracking (forces and torques) *including* the force-torque
  cross term -- the minimum-norm energy is a quadratic form u^T pinv(W)^T pinv(W) u, and its
  force-torque block is not 0 where the module centroid is off the mass centre, so the two
  parts are not independent.
* position RMS: sqrt(mean ||p - p_ref||^2) (m) over all samples ("with take-off") and over the
  samples at t >= t_takeoff ("without"); attitude RMS: the same of the geodesic angle (rad).
* saturated samples: samples in which some module's applied thrust is at its max thrust.
* lift-off time: the first sample with the true z above its start + 0.05 m (None: never);
  over-limit samples: commanded thrusts above the available max thrust + 1e-6 N (whole
  flight); governor minimum: the smallest factor of the controller's reference governor
  (1: it never slowed the reference).
* outcome: "ok" or how the flight failed (:mod:`.flight_outcome`).

Arrays follow :class:`modquad_bringup.runner.RunResult`: quaternions (w, x, y, z) structure ->
world, thrusts (N, n) in N, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.geometry import GRAVITY
from modquad_common.structure import FlightStructure
from modquad_ctrl.allocation import MinNormAllocator
from modquad_sim.metrics import quaternion_angle, SATURATION_FRACTION

from .flight_outcome import classify_flight, OK

FloatArray = npt.NDArray[np.float64]


class FlightMetricsError(ModquadError):
    """Inputs of a flight metric are unusable (shapes, empty window, non-positive rate)."""


def gravity_in_structure_frame(quaternions: npt.ArrayLike) -> FloatArray:
    """R^T z (N, 3): world up expressed in the structure frame, for quaternions (N, 4) (w, x, y, z)
    structure -> world (the third row of R).
    """
    q = np.asarray(quaternions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise FlightMetricsError(f"quaternions must be (N, 4), got {q.shape}")
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def hover_energy_per_sample(
    pseudo_inverse: npt.ArrayLike,
    mass: float,
    quaternions: npt.ArrayLike,
    gravity: float = GRAVITY,
) -> FloatArray:
    """h_k (N,), N^2: minimum-norm energy of the gravity-compensating wrench [R_k^T M g z; 0].

    Parameters
    ----------
    pseudo_inverse : (3n, 6) pinv(W) of the structure (forces of module i in rows 3i..3i+2).
    mass : M, kg.
    quaternions : (N, 4) attitude (w, x, y, z), structure -> world.
    """
    p = np.asarray(pseudo_inverse, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 6:
        raise FlightMetricsError(f"pseudo_inverse must be (3n, 6), got {p.shape}")
    force_columns = p[:, :3]
    gram = force_columns.T @ force_columns  # (3, 3), 1 / N^0: energy per N^2 of force
    f = gravity_in_structure_frame(quaternions) * (mass * gravity)
    return np.einsum("ki,ij,kj->k", f, gram, f)


@dataclass(frozen=True)
class EnergySplit:
    """Thrust energy of a flight window and its parts (see the module docstring).

    Attributes
    ----------
    sample_rate : Hz of the samples.
    total_sum, hover_sum, rest_sum : N^2, per-sample sums (rest = total - hover).
    total_integral, hover_integral, rest_integral : N^2 s, the same divided by the rate.
    """

    sample_rate: float
    total_sum: float
    hover_sum: float
    rest_sum: float

    @property
    def total_integral(self) -> float:
        return self.total_sum / self.sample_rate

    @property
    def hover_integral(self) -> float:
        return self.hover_sum / self.sample_rate

    @property
    def rest_integral(self) -> float:
        return self.rest_sum / self.sample_rate


def energy_split(
    thrusts: npt.ArrayLike, hover_energy: npt.ArrayLike, sample_rate: float
) -> EnergySplit:
    """Split sum_k sum_i T_i,k^2 of thrusts (N, n) (N) into sum_k h_k (hover_energy (N,)) and the
    rest, at ``sample_rate`` Hz.
    """
    t = np.asarray(thrusts, dtype=np.float64)
    h = np.asarray(hover_energy, dtype=np.float64)
    if t.ndim != 2 or h.shape != (t.shape[0],) or t.shape[0] == 0:
        raise FlightMetricsError(
            f"thrusts (N, n) and hover_energy (N,) must match, got {t.shape}, {h.shape}"
        )
    if not (np.isfinite(sample_rate) and sample_rate > 0):
        raise FlightMetricsError(f"sample_rate must be > 0 Hz, got {sample_rate}")
    total = float(np.sum(t * t))
    hover = float(np.sum(h))
    return EnergySplit(float(sample_rate), total, hover, total - hover)


def rms(errors: npt.ArrayLike, times: npt.ArrayLike, start: float = 0.0) -> float:
    """sqrt(mean e^2) of errors (N,) or of their norms (N, d) over the samples with
    time >= start.
    """
    e = np.asarray(errors, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if e.ndim == 2:
        e = np.linalg.norm(e, axis=1)
    if e.ndim != 1 or t.shape != e.shape:
        raise FlightMetricsError(
            f"errors (N,) / (N, d) and times (N,) must match, got {e.shape}, {t.shape}"
        )
    window = t >= start - 1e-12
    if not np.any(window):
        raise FlightMetricsError(f"no sample at or after t = {start} s")
    return float(np.sqrt(np.mean(e[window] ** 2)))


def saturated_samples(thrusts: npt.ArrayLike, max_thrusts: npt.ArrayLike) -> int:
    """Samples of thrusts (N, n) in which some module is at its max thrust (N,)."""
    t = np.asarray(thrusts, dtype=np.float64)
    return int(
        np.count_nonzero(np.any(t >= SATURATION_FRACTION * np.asarray(max_thrusts)[None], axis=1))
    )


@dataclass(frozen=True)
class FlightFigures:
    """One flight's row of Table I (see the module docstring for each definition).

    ``energy`` covers the samples at t >= takeoff; RMS figures say which window they cover.
    """

    energy: EnergySplit
    position_rms_all: float
    position_rms: float
    attitude_rms: float
    saturated_samples: int
    takeoff: float
    lift_off_time: float | None = None
    over_limit_samples: int = 0
    governor_min_scale: float = 1.0
    outcome: str = OK


@dataclass(frozen=True, eq=False)
class FlightTraces:
    """Time series of one flight for Fig. 6 (all (N,)): t s, position error m, attitude error
    rad, cumulative thrust energy above the hover part N^2 s (from t = takeoff on).
    """

    times: FloatArray
    position_error: FloatArray
    attitude_error: FloatArray
    energy_above_hover: FloatArray


def flight_traces(result: Any, structure: FlightStructure, takeoff: float) -> FlightTraces:
    """Fig. 6 traces of a :class:`modquad_bringup.runner.RunResult` flown by ``structure``."""
    times = result.times
    position_error = np.linalg.norm(result.states[:, 0:3] - result.reference_positions, axis=1)
    attitude_error = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    hover = hover_energy_per_sample(
        MinNormAllocator.from_structure(structure).pseudo_inverse,
        structure.total_mass,
        result.states[:, 6:10],
    )
    thrust = result.actuators[:, :, 2]
    dt = float(np.median(np.diff(times)))
    above = np.where(times >= takeoff - 1e-12, np.sum(thrust * thrust, axis=1) - hover, 0.0) * dt
    return FlightTraces(times, position_error, attitude_error, np.cumsum(above))


def flight_figures(result: Any, structure: FlightStructure, takeoff: float) -> FlightFigures:
    """Table I figures of a run (:class:`modquad_bringup.runner.RunResult`) flown by ``structure``;
    ``takeoff`` s is the end of the take-off transient (left out of the windowed figures).
    """
    times = result.times
    window = times >= takeoff - 1e-12
    if not np.any(window):
        raise FlightMetricsError(f"the flight ends before the take-off window {takeoff} s")
    rate = 1.0 / float(np.median(np.diff(times)))
    hover = hover_energy_per_sample(
        MinNormAllocator.from_structure(structure).pseudo_inverse,
        structure.total_mass,
        result.states[window, 6:10],
    )
    thrust = result.actuators[:, :, 2]
    position_error = result.states[:, 0:3] - result.reference_positions
    attitude_error = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    return FlightFigures(
        energy=energy_split(thrust[window], hover, rate),
        position_rms_all=rms(position_error, times),
        position_rms=rms(position_error, times, takeoff),
        attitude_rms=rms(attitude_error, times, takeoff),
        saturated_samples=saturated_samples(thrust, structure.max_thrusts),
        takeoff=float(takeoff),
        lift_off_time=result.lift_off_time,
        over_limit_samples=int(np.count_nonzero(result.over_limit)),
        governor_min_scale=float(np.min(result.governor_scales)),
        outcome=classify_flight(
            times,
            result.states[:, 2],
            np.linalg.norm(position_error, axis=1),
            attitude_error,
            takeoff,
        ),
    )
