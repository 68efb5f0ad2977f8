"""Named exceptions of the planning core (the inventory and structure errors of the shared model
are in :mod:`modquad_common.errors`).

Every domain error derives from :class:`modquad_common.errors.ModquadError` (a ``ValueError``),
so the ROS nodes and the CLI can turn any of them into ``success=false`` / a one-line message
without catching programming errors by accident.
"""

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError


class UnknownMethodError(ModquadError):
    """The requested optimizer method is not one of the known names."""


class SettingsError(ModquadError):
    """An optimizer or planner setting is out of its range."""


class ExhaustiveTooLargeError(ModquadError):
    """The exhaustive baseline was asked for more modules than it can enumerate."""


class NoOverActuatedLayoutError(ModquadError):
    """The optimizer found no over-actuated (non-collinear, finite-fitness) layout within its
    budget. ``stopped_by`` (a ``StopReason``) says why it stopped, e.g. the time limit before one
    GA generation.
    """

    def __init__(self, message: str, stopped_by: str) -> None:
        super().__init__(message)
        self.stopped_by = stopped_by


class InfeasibleHoverError(ModquadError):
    """No layout was found whose minimum-norm hover allocation stays within every module's
    max thrust. ``best_cells`` holds the layout of largest (negative) margin ``best_margin``
    (N).
    """

    def __init__(
        self, message: str, best_cells: npt.NDArray[np.int64], best_margin: float
    ) -> None:
        super().__init__(message)
        self.best_cells = best_cells
        self.best_margin = best_margin
