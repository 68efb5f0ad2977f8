"""The disturbances of a flight as one settings value (what the simulator node's parameters and
``RunConfig`` carry): the shipped kinds by name, any further :class:`~.base.Disturbance` in
``others``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from modquad_sim.errors import SimSettingsError

from .base import Disturbance
from .gust import GustParams
from .payload import Payload
from .wind import Wind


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
    others : tuple of Disturbance
        Any further disturbance (an implementation of :class:`~.base.Disturbance`), applied
        after the ones above in this order.
    """

    wind_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust: GustParams = field(default_factory=GustParams)
    payload: Payload | None = None
    others: tuple[Disturbance, ...] = ()

    def __post_init__(self) -> None:
        wind = Wind(self.wind_force, self.wind_torque)  # validates both vectors
        object.__setattr__(self, "wind_force", wind.force)
        object.__setattr__(self, "wind_torque", wind.torque)
        if not isinstance(self.gust, GustParams):
            raise SimSettingsError("gust must be a GustParams")
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise SimSettingsError("payload must be a Payload or None")
        others = tuple(self.others)
        if not all(callable(getattr(d, "start", None)) for d in others):
            raise SimSettingsError("others must be Disturbance implementations")
        object.__setattr__(self, "others", others)

    def items(self) -> tuple[Disturbance, ...]:
        """The disturbances in the order the simulator sums and applies them: the wind first
        (always: its wrench, zero when calm, starts the sum), the gust when any sigma is > 0,
        the payload when set, then ``others``.
        """
        items: list[Disturbance] = [Wind(self.wind_force, self.wind_torque)]
        if self.gust.active:
            items.append(self.gust)
        if self.payload is not None:
            items.append(self.payload)
        return (*items, *self.others)


__all__ = ["Disturbances"]
