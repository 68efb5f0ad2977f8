"""External disturbances on the structure: wind (constant), gusts (seeded, filtered noise) and a
payload mass step.

Wrench. The disturbance adds a force ``f = wind_force + gust_force(t)`` (N, **world** frame: wind
blows in the world) and a torque ``tau = wind_torque + gust_torque(t)`` (N m, **structure**
frame, about the mass centre) to the body:

    M dv/dt   = R sum_i F_i + M g + f
    J_S dw/dt = sum_i d_i x F_i - w x J_S w + tau

Gust model: each of the 6 components (3 force, 3 torque) is an independent first-order
Gauss-Markov process (Ornstein-Uhlenbeck, the first-order form of the Dryden model, whose
longitudinal component is a first-order filter of white noise with time constant L / V):

    dx = -x / tau_g dt + sigma sqrt(2 / tau_g) dW

stationary, zero mean, standard deviation sigma, autocorrelation exp(-|dt| / tau_g). It is
sampled exactly on a grid of period h (:attr:`GustParams.sample_period`) and held in between:

    x_{k+1} = phi x_k + sigma sqrt(1 - phi^2) w_k,   phi = exp(-h / tau_g),  w_k ~ N(0, 1)

with x_0 drawn from the stationary law, so every sample has mean 0, variance sigma^2 and lag-k
correlation phi^k. The draws come from a numpy Generator passed in (deterministic for a seed).

Payload: a body of mass ``m_p`` (kg) and principal moments ``I_p`` (kg m^2, about its own centre,
axes parallel to the structure's) fixed **at the structure's mass centre** from time ``t_p``
after the flight start: M' = M + m_p, J_S' = J_S + diag(I_p); the mass centre and the module
positions d_i do not move (an off-centre payload is not modelled). It joins without an impulse:
it moves with the structure's velocity when it is attached.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]

#: Default gust time constant, s: L / V for a low-altitude turbulence scale length of a few
#: metres at a few m/s of relative wind.
DEFAULT_GUST_TIME_CONSTANT = 1.0
#: Default gust sample (hold) period, s: one control period at 100 Hz, 1/100 of tau_g.
DEFAULT_GUST_SAMPLE_PERIOD = 0.01


def _vector(value: Any, name: str, nonnegative: bool = False) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SimSettingsError(f"{name} must be 3 numbers, got {value!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise SimSettingsError(f"{name} must be 3 finite numbers, got {value!r}")
    if nonnegative and min(values) < 0.0:
        raise SimSettingsError(f"{name} must be >= 0 per axis, got {value!r}")
    x, y, z = values
    return x, y, z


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
            self, "force_std", _vector(self.force_std, "gust force_std", nonnegative=True)
        )
        object.__setattr__(
            self, "torque_std", _vector(self.torque_std, "gust torque_std", nonnegative=True)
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


@dataclass(frozen=True)
class Payload:
    """A payload fixed at the structure's mass centre from ``time`` on (module docstring).

    Attributes
    ----------
    mass : float
        m_p, kg (> 0).
    inertia : tuple of 3 floats
        Principal moments about the payload's centre, structure axes, kg m^2 (>= 0).
    time : float
        s after the flight start (>= 0).
    """

    mass: float
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0.0):
            raise SimSettingsError(f"payload mass must be finite and > 0 kg, got {self.mass!r}")
        object.__setattr__(
            self, "inertia", _vector(self.inertia, "payload inertia", nonnegative=True)
        )
        if not (math.isfinite(self.time) and self.time >= 0.0):
            raise SimSettingsError(f"payload time must be a finite time >= 0 s, got {self.time!r}")

    def added_to(self, mass: float, inertia: npt.ArrayLike) -> tuple[float, FloatArray]:
        """(M + m_p kg, J_S + diag(I_p) (3, 3) kg m^2) of a body of mass M and inertia J_S."""
        return mass + self.mass, np.asarray(inertia, dtype=np.float64) + np.diag(self.inertia)


@dataclass(frozen=True)
class Disturbances:
    """Everything that pushes the structure besides its modules and gravity.

    Attributes
    ----------
    wind_force : tuple of 3 floats
        Constant force, N, world frame.
    wind_torque : tuple of 3 floats
        Constant torque about the mass centre, N m, structure frame.
    gust : GustParams
        Gust process added to both (inactive when every sigma is 0).
    payload : Payload or None
        Payload mass step (None = none).
    """

    wind_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust: GustParams = field(default_factory=GustParams)
    payload: Payload | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "wind_force", _vector(self.wind_force, "wind_force"))
        object.__setattr__(self, "wind_torque", _vector(self.wind_torque, "wind_torque"))
        if not isinstance(self.gust, GustParams):
            raise SimSettingsError("gust must be a GustParams")
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise SimSettingsError("payload must be a Payload or None")

    @property
    def wind(self) -> FloatArray:
        """(6,) constant part: force N (world), torque N m (structure)."""
        return np.array(self.wind_force + self.wind_torque)

    @property
    def any_wrench(self) -> bool:
        """True when any external force or torque acts (wind or gust)."""
        return bool(np.any(self.wind != 0.0)) or self.gust.active


def gust_start(gust: GustParams, rng: np.random.Generator) -> FloatArray:
    """First gust sample (6,) drawn from the stationary law N(0, sigma^2) per component."""
    return gust.stds * rng.standard_normal(6)


def gust_next(sample: npt.ArrayLike, gust: GustParams, rng: np.random.Generator) -> FloatArray:
    """The gust sample (6,) one sample period after ``sample`` (6,) (exact discretisation)."""
    phi = gust.correlation
    return phi * np.asarray(sample, dtype=np.float64) + gust.stds * math.sqrt(
        1.0 - phi * phi
    ) * rng.standard_normal(6)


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


__all__ = [
    "DEFAULT_GUST_SAMPLE_PERIOD",
    "DEFAULT_GUST_TIME_CONSTANT",
    "Disturbances",
    "GustParams",
    "Payload",
    "gust_next",
    "gust_series",
    "gust_start",
]
