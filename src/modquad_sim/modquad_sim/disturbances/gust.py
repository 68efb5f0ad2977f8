"""Gusts: seeded first-order Gauss-Markov noise on the external force and torque.

Gust model: each of the 6 components (3 force, 3 torque) is an independent first-order
Gauss-Markov process (Ornstein-Uhlenbeck, the first-order form of the Dryden model, whose
longitudinal component is a first-order filter of white noise with time constant L / V):

    dx = -x / tau_g dt + sigma sqrt(2 / tau_g) dW

stationary, zero mean, standard deviation sigma, autocorrelation exp(-|dt| / tau_g). It is
sampled exactly on a grid of period h (:attr:`GustParams.sample_period`) and held in between:

    x_{k+1} = phi x_k + sigma sqrt(1 - phi^2) w_k,   phi = exp(-h / tau_g),  w_k ~ N(0, 1)

with x_0 drawn from the stationary law, so every sample has mean 0, variance sigma^2 and lag-k
correlation phi^k. The draws come from a numpy Generator passed in (deterministic for a seed).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from modquad_sim.dynamics import StructureBody
from modquad_sim.errors import SimSettingsError

from .base import vector3

FloatArray = npt.NDArray[np.float64]

#: Default gust time constant, s: L / V for a low-altitude turbulence scale length of a few
#: metres at a few m/s of relative wind.
DEFAULT_GUST_TIME_CONSTANT = 1.0
#: Default gust sample (hold) period, s: one control period at 100 Hz, 1/100 of tau_g.
DEFAULT_GUST_SAMPLE_PERIOD = 0.01


@dataclass(frozen=True)
class GustParams:
    """The gust process (see the module docstring).

    Attributes
    ----------
    force_std : tuple of 3 floats
        sigma of the gust force per world axis (x, y, z), N (>= 0).
    torque_std : tuple of 3 floats
        sigma of the gust torque per structure axis, N m (>= 0).
    time_constant : float
        tau_g, s (> 0): correlation time of every component.
    sample_period : float
        h, s (> 0): the process is sampled every h and held in between (the simulator needs h to
        be a multiple of its physics step).
    """

    force_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant: float = DEFAULT_GUST_TIME_CONSTANT
    sample_period: float = DEFAULT_GUST_SAMPLE_PERIOD

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "force_std", vector3(self.force_std, "gust force_std", nonnegative=True)
        )
        object.__setattr__(
            self, "torque_std", vector3(self.torque_std, "gust torque_std", nonnegative=True)
        )
        for name in ("time_constant", "sample_period"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise SimSettingsError(f"gust {name} must be a finite time > 0 s, got {value!r}")

    @property
    def stds(self) -> FloatArray:
        """(6,) sigma of (force x, y, z N; torque x, y, z N m)."""
        return np.array(self.force_std + self.torque_std)

    @property
    def active(self) -> bool:
        """True when any component has sigma > 0."""
        return bool(np.any(self.stds > 0.0))

    @property
    def correlation(self) -> float:
        """Phi = exp(-h / tau_g): correlation of consecutive samples."""
        return math.exp(-self.sample_period / self.time_constant)

    @property
    def period_ns(self) -> int:
        """Sample period h, ns."""
        return round(self.sample_period * 1e9)

    def check_step(self, step_ns: int) -> None:
        """The sample period must be a multiple of the physics step (a sample starts a step)."""
        if self.active and self.period_ns % step_ns:
            raise SimSettingsError(
                f"gust sample_period {self.sample_period} s must be a multiple of the physics "
                f"step {step_ns} ns"
            )

    def start(self, start_ns: int, rng: np.random.Generator) -> _GustProcess:
        """The process from its stationary law at ``start_ns``, drawing from ``rng``."""
        return _GustProcess(self, start_ns, rng)


def gust_start(gust: GustParams, rng: np.random.Generator) -> FloatArray:
    """First gust sample (6,) drawn from the stationary law N(0, sigma^2) per component."""
    return gust.stds * rng.standard_normal(6)


def gust_next(sample: npt.ArrayLike, gust: GustParams, rng: np.random.Generator) -> FloatArray:
    """The gust sample (6,) one sample period after ``sample`` (6,) (exact discretisation)."""
    phi = gust.correlation
    return _gust_step(sample, phi, _innovation_scale(gust, phi), rng)


def _innovation_scale(gust: GustParams, phi: float) -> FloatArray:
    """The scale sigma sqrt(1 - phi^2) (6,) of the fresh draw of each sample."""
    return gust.stds * math.sqrt(1.0 - phi * phi)


def _gust_step(
    sample: npt.ArrayLike, phi: float, innovation: FloatArray, rng: np.random.Generator
) -> FloatArray:
    return phi * np.asarray(sample, dtype=np.float64) + innovation * rng.standard_normal(6)


def gust_series(gust: GustParams, count: int, rng: np.random.Generator) -> FloatArray:
    """``count`` consecutive gust samples (count, 6), one per sample period, as the simulator
    draws them (first :func:`gust_start`, then :func:`gust_next`).
    """
    samples = np.empty((count, 6))
    if count == 0:
        return samples
    samples[0] = gust_start(gust, rng)
    for k in range(1, count):
        samples[k] = gust_next(samples[k - 1], gust, rng)
    return samples


class _GustProcess:
    """The gust samples of one flight: the first at the start, one more every sample period."""

    def __init__(self, gust: GustParams, start_ns: int, rng: np.random.Generator) -> None:
        self.gust, self.rng = gust, rng
        self.wrench: FloatArray | None = gust_start(gust, rng)
        self.next_event_ns: int | None = start_ns + gust.period_ns
        # gust_next's constants, computed once (a sample is drawn every control period)
        self._phi = gust.correlation
        self._innovation = _innovation_scale(gust, self._phi)
        self._period_ns = gust.period_ns

    def apply_due(self, now_ns: int, body: StructureBody) -> StructureBody:
        """Draw every sample whose time has come (the last one is held); the body stays."""
        assert self.next_event_ns is not None and self.wrench is not None
        while self.next_event_ns <= now_ns:
            self.wrench = _gust_step(self.wrench, self._phi, self._innovation, self.rng)
            self.next_event_ns += self._period_ns
        return body


__all__ = [
    "DEFAULT_GUST_SAMPLE_PERIOD",
    "DEFAULT_GUST_TIME_CONSTANT",
    "GustParams",
    "gust_next",
    "gust_series",
    "gust_start",
]
