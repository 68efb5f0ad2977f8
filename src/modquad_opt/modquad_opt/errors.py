"""Named exceptions of the planning core.

Every domain error derives from :class:`modquad_common.errors.ModquadError` (a ``ValueError``),
so the ROS nodes and the CLI can turn any of them into ``success=false`` / a one-line message
without catching programming errors by accident.
"""

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError


class InventoryError(ModquadError):
    """The module inventory (file, request or list) is unusable."""


class InventoryFileError(InventoryError):
    """The inventory file is missing, unreadable or not valid YAML of the documented schema."""


class TooFewModulesError(InventoryError):
    """Fewer than three modules: a planar structure of n < 3 modules is always collinear."""


class TooManyModulesError(InventoryError):
    """More modules than the planner supports (see ``inventory.MAX_MODULES``)."""


class DuplicateModuleIdError(InventoryError):
    """Two modules share one id."""


class InvalidModuleError(InventoryError):
    """A module has a non-finite or non-positive mass, inertia or max thrust."""


class StructureError(ModquadError):
    """An AIM, cell layout or structure file does not describe a valid flight structure."""


class AsymmetricLinkError(StructureError):
    """A link of the AIM is not mirrored on the opposite face of the other module."""


class DisconnectedStructureError(StructureError):
    """The AIM is not one connected tree (a module is unreachable, or a link closes a cycle)."""


class OverlapError(StructureError):
    """Two modules occupy one grid cell."""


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
