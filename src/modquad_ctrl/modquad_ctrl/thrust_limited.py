"""The thrust-limited allocation method (``allocation: thrust_limited``).

A reachable demand u gets min sum |F_i|^2 subject to W F = u and |F_i| <= T_i (one second-order
cone per module): pinv(W) u when it respects every limit (the fast path), else the exact
semi-smooth Newton method on the 6-D dual of :mod:`.dual_solver`. A demand out of reach gets the
lexicographic reachable wrench of :mod:`.priority` -- weight support along world z, the torque
and the horizontal force in the order of the method's :class:`~.priority.Priority`, each level
keeping at least (1 - eps) of its largest reachable fraction given the levels above, the levels
below using what remains -- with the status of the first level that was cut.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from .allocation import AllocationError, AllocationResult, check_wrench, MinNormAllocator
from .priority import allocate_limited, DEFAULT_PRIORITY, Priority

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ThrustLimitedAllocator(MinNormAllocator):
    """Thrust-limited allocation (module docstring); ``priority`` what an unreachable demand
    keeps first (:class:`~.priority.Priority`: order and margin).
    """

    method: ClassVar[str] = "thrust_limited"
    bounded: ClassVar[bool] = True

    priority: Priority = DEFAULT_PRIORITY

    def allocate(
        self,
        wrench: npt.ArrayLike,
        limits: npt.ArrayLike,
        warm_start: FloatArray | None = None,
        up: npt.ArrayLike | None = None,
        previous: AllocationResult | None = None,
    ) -> AllocationResult:
        """Module forces of minimum sum |F_i|^2 with W F = wrench and |F_i| <= limits_i (n,) N, or
        the lexicographic reachable wrench (:func:`.priority.allocate_limited`; ``up`` (3,) the
        world vertical in the structure frame, None = structure z; ``previous`` the last result,
        whose stages warm-start these).
        """
        u = check_wrench(wrench)
        t = np.asarray(limits, dtype=np.float64)
        if t.shape != (self.n,) or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise AllocationError(f"limits must be {self.n} finite thrusts >= 0 N, got {t!r}")
        return allocate_limited(
            self.matrix,
            self.pseudo_inverse,
            t,
            u,
            warm_start,
            up,
            self.priority.order,
            self.priority.margin,
            previous,
        )


__all__ = ["ThrustLimitedAllocator"]
