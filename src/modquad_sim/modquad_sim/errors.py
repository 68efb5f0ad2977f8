"""Named exceptions of the simulator core (all derive from
:class:`modquad_common.errors.ModquadError`).
"""

from modquad_common.errors import ModquadError


class SimulationError(ModquadError):
    """Base class of simulator input and run-time errors."""


class SimSettingsError(SimulationError):
    """A simulator parameter (rate, time constant, noise std, ...) is out of its range."""


class CommandError(SimulationError):
    """A module command is unusable: wrong length, or NaN / inf entries."""


class SimulationDivergedError(SimulationError):
    """The integrated state left the physical range (NaN, inf or absurd speed / rate / distance):
    the simulation stops instead of publishing garbage.
    """
