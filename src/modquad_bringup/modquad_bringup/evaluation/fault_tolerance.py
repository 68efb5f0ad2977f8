"""Beyond the paper: how well a planned layout survives the loss of one module.

A module that dies keeps its mass and cell but gives no thrust. A *level hover* after the loss
exists when the remaining modules, each within [0, max thrust], can carry the weight with no
torque about the mass centre. The modules are coplanar (z = 0) and a level hover needs no
horizontal force, so the vertical thrusts decide it (a horizontal thrust component only adds
yaw torque and thrust magnitude). The best remaining *hover margin* is the linear program

    maximise t  over f (thrusts of the n - 1 remaining modules, N) and t (N)
    s.t.  sum_j f_j = M g,  sum_j f_j x_j = 0,  sum_j f_j y_j = 0,  0 <= f_j <= T_max,j - t

(x_j, y_j: module positions about the mass centre, m): t >= 0 iff a level hover within the
limits exists, and t is the thrust every remaining module still has in reserve. Where the
remaining modules are collinear the structure is under-actuated (no torque about their line):
no controllable hover, margin -inf. So is a weight whose centre lies outside the remaining
modules' hull (the LP has no f >= 0).

This is an exact feasibility test, independent of the allocation method the controller uses
(minimum-norm may not find a hover that exists: it ignores the limits).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog

from modquad_common.geometry import GRAVITY
from modquad_common.structure import FlightStructure, is_collinear

FloatArray = npt.NDArray[np.float64]


def remaining_hover_margin(structure: FlightStructure, dead: int) -> float:
    """Largest t (N) of the module docstring's LP with module index ``dead`` given no thrust;
    -inf when no level hover with non-negative thrusts exists (or the rest is collinear).
    """
    n = structure.n
    if not 0 <= dead < n:
        raise ValueError(f"dead module index {dead} outside 0..{n - 1}")
    keep = np.arange(n) != dead
    if n - 1 < 3 or bool(is_collinear(structure.cells[keep])):
        return -math.inf
    xy = structure.positions[keep, :2]
    max_thrusts = np.asarray(structure.max_thrusts, dtype=np.float64)[keep]
    m = n - 1
    # variables [f_1 .. f_m, t]; minimise -t
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    equality = np.zeros((3, m + 1))
    equality[0, :m] = 1.0
    equality[1, :m] = xy[:, 0]
    equality[2, :m] = xy[:, 1]
    weight = structure.total_mass * GRAVITY
    upper = np.hstack([np.eye(m), np.ones((m, 1))])  # f_j + t <= T_max,j
    bounds = [(0.0, None)] * m + [(None, None)]
    result = linprog(
        cost,
        A_ub=upper,
        b_ub=max_thrusts,
        A_eq=equality,
        b_eq=[weight, 0.0, 0.0],
        bounds=bounds,
        method="highs",
    )
    if result.status == 2:  # infeasible: the weight is outside the remaining modules' reach
        return -math.inf
    if result.status != 0:
        raise RuntimeError(f"hover-margin LP failed: {result.message}")
    return float(-result.fun)


@dataclass(frozen=True)
class SingleLossTolerance:
    """Single-module losses of one structure.

    Attributes
    ----------
    margins : (n,) N, best remaining hover margin with module i dead (-inf: no level hover).
    intact_margin : N, the same LP with every module alive.
    """

    margins: FloatArray
    intact_margin: float

    @property
    def feasible_fraction(self) -> float:
        """Share of single losses after which a level hover within the limits exists."""
        return float(np.mean(self.margins >= 0.0))

    @property
    def worst_margin(self) -> float:
        """N, the smallest remaining hover margin over the single losses."""
        return float(np.min(self.margins))

    @property
    def worst_module(self) -> int:
        """Index of the module whose loss leaves the smallest margin."""
        return int(np.argmin(self.margins))


def intact_hover_margin(structure: FlightStructure) -> float:
    """The LP's margin with no module lost (N): the best-case hover reserve of the layout."""
    xy = structure.positions[:, :2]
    n = structure.n
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    equality = np.zeros((3, n + 1))
    equality[0, :n] = 1.0
    equality[1, :n] = xy[:, 0]
    equality[2, :n] = xy[:, 1]
    result = linprog(
        cost,
        A_ub=np.hstack([np.eye(n), np.ones((n, 1))]),
        b_ub=np.asarray(structure.max_thrusts, dtype=np.float64),
        A_eq=equality,
        b_eq=[structure.total_mass * GRAVITY, 0.0, 0.0],
        bounds=[(0.0, None)] * n + [(None, None)],
        method="highs",
    )
    if result.status != 0:
        raise RuntimeError(f"hover-margin LP failed: {result.message}")
    return float(-result.fun)


def single_loss_tolerance(structure: FlightStructure) -> SingleLossTolerance:
    """Every single-module loss of ``structure`` (module docstring)."""
    margins = np.array([remaining_hover_margin(structure, i) for i in range(structure.n)])
    return SingleLossTolerance(margins, intact_hover_margin(structure))


def flown_modules(
    tolerance: SingleLossTolerance, rng: np.random.Generator, count: int
) -> tuple[int, ...]:
    """The fixed sample of modules to kill in flight: the worst-case module, then ``count`` - 1
    others drawn without replacement by ``rng``.
    """
    n = tolerance.margins.size
    worst = tolerance.worst_module
    others = [i for i in range(n) if i != worst]
    drawn = rng.choice(others, size=min(count - 1, len(others)), replace=False)
    return (worst, *(int(i) for i in drawn))
