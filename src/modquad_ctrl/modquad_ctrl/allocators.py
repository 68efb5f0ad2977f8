"""The allocation methods by name: the one table the controller, its node and the closed loop
choose from (``allocation`` parameter, ``--allocation``).

Adding a method: a class implementing :class:`~.allocation.Allocator` in a module of its own,
one entry in :data:`ALLOCATORS`; the contract test finds it there.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from .allocation import AllocationError, Allocator, MinNormAllocator
from .thrust_limited import ThrustLimitedAllocator

FloatArray = npt.NDArray[np.float64]

#: A method's class: built from the module positions (n, 3) m -- a bounded one (``bounded``)
#: also from a keyword ``priority`` (:class:`~.priority.Priority`).
AllocatorFactory = Callable[..., Allocator]

#: Every allocation method: name -> its class (the first is not the default: see
#: :data:`DEFAULT_ALLOCATION`).
ALLOCATORS: dict[str, AllocatorFactory] = {
    MinNormAllocator.method: MinNormAllocator,
    ThrustLimitedAllocator.method: ThrustLimitedAllocator,
}
#: The names, in table order (parameter choices, CLI choices).
ALLOCATION_METHODS = tuple(ALLOCATORS)
#: The default method of the controller, its node and the closed loop.
DEFAULT_ALLOCATION = ThrustLimitedAllocator.method


def allocator_class(method: str) -> AllocatorFactory:
    """The class of allocation ``method``; raises AllocationError naming the choices."""
    try:
        return ALLOCATORS[method]
    except (KeyError, TypeError):
        raise AllocationError(
            f"allocation must be one of {', '.join(ALLOCATION_METHODS)}, got {method!r}"
        ) from None


__all__ = [
    "ALLOCATION_METHODS",
    "ALLOCATORS",
    "DEFAULT_ALLOCATION",
    "AllocatorFactory",
    "allocator_class",
]
