"""External disturbances on the structure: wind (constant), gusts (seeded, filtered noise) and a
payload mass step.

Wrench. The disturbance adds a force ``f = wind_force + gust_force(t)`` (N, **world** frame: wind
blows in the world) and a torque ``tau = wind_torque + gust_torque(t)`` (N m, **structure**
frame, about the mass centre) to the body:

    M dv/dt   = R sum_i F_i + M g + f
    J_S dw/dt = sum_i d_i x F_i - w x J_S w + tau

The gust model is in :mod:`.gust`, the payload in :mod:`.payload`, the wind in :mod:`.wind`.
Each is a :class:`~.base.Disturbance` (the contract in :mod:`.base`); the simulator holds the
list of :meth:`Disturbances.items` and treats every entry alike. A new kind is one new module
implementing the contract, one entry in :data:`DISTURBANCES`, and its use in ``others`` (or a
field of :class:`Disturbances` when the simulator node should expose it as parameters).
"""

from .base import Disturbance, DisturbanceProcess
from .bundle import Disturbances
from .gust import (
    DEFAULT_GUST_SAMPLE_PERIOD,
    DEFAULT_GUST_TIME_CONSTANT,
    gust_next,
    gust_series,
    gust_start,
    GustParams,
)
from .payload import Payload
from .wind import Wind

#: Every disturbance kind: name -> class implementing :class:`Disturbance` (the registry the
#: contract test walks).
DISTURBANCES: dict[str, type] = {"wind": Wind, "gust": GustParams, "payload": Payload}

__all__ = [
    "DEFAULT_GUST_SAMPLE_PERIOD",
    "DEFAULT_GUST_TIME_CONSTANT",
    "DISTURBANCES",
    "Disturbance",
    "DisturbanceProcess",
    "Disturbances",
    "GustParams",
    "Payload",
    "Wind",
    "gust_next",
    "gust_series",
    "gust_start",
]
