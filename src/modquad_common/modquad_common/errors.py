"""Named errors of the shared model: the base of every modquad error, and the inventory and
structure error families (raised by :mod:`.inventory`, :mod:`.structure` and the message
conversion of :mod:`.ros.structure_msgs`; the cores of opt, sim and ctrl derive their own from
:class:`ModquadError`).
"""


class ModquadError(ValueError):
    """Base class of every input or domain error raised by the modquad cores.

    A ``ValueError``, so the ROS nodes and the CLIs can turn any of them into ``success=false`` /
    a one-line message without catching programming errors by accident.
    """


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
