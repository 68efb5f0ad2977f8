"""Force-decomposition allocation and the module inverse kinematics (paper Sec. III-D).

The body wrench u = [force; torque] (structure frame, N and N m about the mass centre) is linear
in the stacked module forces F = (F_1, ..., F_n) (structure frame, N):

    u = W F,   W = [I ... I; [d_1]x ... [d_n]x]
    (6 x 3n, :func:`modquad_common.structure.allocation_matrix`)

so any wrench of a full-rank structure is produced by the minimum-norm forces F = pinv(W) u
(minimum sum |F_i|^2, the thrust-energy measure of the paper). W has rank 6 exactly when the
modules are not collinear; a collinear structure cannot make a torque about its own line and
raises :class:`UnderActuatedError`.

Each module then realises its force with tilt alpha, twist beta and thrust T >= 0 (DESIGN.md):
F_i = [sin b, -sin a cos b, cos a cos b] T, inverted by :func:`inverse_kinematics`.

The allocation methods share one contract, :class:`Allocator`: built from the module positions
of a full-rank set of modules (a bounded method also takes a ``priority``,
:class:`~.priority.Priority`), ``allocate(wrench, limits, warm_start, up, previous)`` returns
an :class:`AllocationResult`. :class:`MinNormAllocator` (``allocation: min_norm``) applies no
thrust bound (the simulator then saturates T at the module);
:class:`~.thrust_limited.ThrustLimitedAllocator` (``allocation: thrust_limited``) solves the
thrust-limited problem (one second-order cone |F_i| <= T_max,i per module), with the
lexicographic priority of :mod:`.priority` when the wrench is out of reach. The methods are
chosen by name from the one table of :mod:`.allocators`; the fault-tolerant wrapper
(:mod:`.fault_tolerant`) runs the chosen one over the modules that are still usable.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
from typing import ClassVar, Protocol

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.geometry import wrap_angle
from modquad_common.structure import allocation_matrix, FlightStructure

FloatArray = npt.NDArray[np.float64]

#: Relative singular-value tolerance of the rank test (sigma_min / sigma_max below it = deficient).
RANK_TOLERANCE = 1e-9


class AllocationError(ModquadError):
    """A wrench cannot be allocated (non-finite or wrongly sized input)."""


class UnderActuatedError(AllocationError):
    """The allocation matrix W has rank < 6 (collinear modules): not every wrench is reachable."""


class AllocationStatus(enum.Enum):
    """How the allocated wrench relates to the demanded one."""

    EXACT = "exact"  # W F = u (limits respected)
    # the first level of the priority order (:mod:`.priority`) that was cut:
    WEIGHT_LIMITED = "weight_limited"  # the force along world z (weight support)
    TORQUE_LIMITED = "torque_limited"  # the torque
    LATERAL_LIMITED = "lateral_limited"  # the horizontal force (weight and torque exact)


@dataclass(frozen=True, eq=False)
class LevelResult:
    """What one priority level of :mod:`.priority` kept of an unreachable demand.

    Attributes
    ----------
    name : "weight" | "torque" | "lateral".
    basis : (6, m) orthonormal basis Q_k of the level in the wrench space (structure frame).
    demand : (m,) d_k = Q_k^T u [N or N m].
    anchor : (m,) a_k, where the level's segment starts (0 unless ``anchor_zero`` is False).
    anchor_zero : whether the levels above allowed this level's component 0 (then ``kept`` is
        the fraction of the demand kept, in its direction).
    kept : s_k, the fraction of the segment a_k -> d_k kept at the level's own stage.
    bound : certified upper bound of s_k*, the largest reachable fraction given the levels above
        (1 when the level was reachable in full).
    fraction : f_k = s_k + r (1 - s_k), the fraction after the refill r.
    multiplier : the stage's max-fraction multiplier (warm start of the next cycle's stage;
        None when the stage solved none).
    exact_multiplier : the dual multiplier of the stage's exact solve at its kept point (warm
        start of the next cycle's; None when it had none).
    """

    name: str
    basis: FloatArray
    demand: FloatArray
    anchor: FloatArray
    anchor_zero: bool
    kept: float
    bound: float
    fraction: float
    multiplier: FloatArray | None = None
    exact_multiplier: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class AllocationResult:
    """One allocation by an :class:`Allocator`.

    Attributes
    ----------
    forces : (n, 3) N, structure frame (|F_i| <= T_i for a bounded method).
    wrench : (6,) W F, the allocated wrench [N; N m].
    error : (6,) demanded minus allocated wrench.
    status : :class:`AllocationStatus`.
    scale : the final fraction of the level ``status`` names (1 when exact).
    iterations : solver iterations spent (0: closed form / fast path).
    multiplier : (6,) dual lambda of the last exact solve (warm start of the next cycle; NaN
        when none ran).
    levels : the priority levels in order (:mod:`.priority`; empty when the demand was
        reachable or the method has no priority).
    refill : r, the fraction of the way from the levels' kept point to u given back at the end
        (1 when exact).
    refill_multiplier : the refill's max-fraction multiplier (warm start), or None.
    """

    forces: FloatArray
    wrench: FloatArray
    error: FloatArray
    status: AllocationStatus
    scale: float
    iterations: int
    multiplier: FloatArray
    levels: tuple[LevelResult, ...] = ()
    refill: float = 1.0
    refill_multiplier: FloatArray | None = None


class Allocator(Protocol):
    """The contract of an allocation method over a full-rank set of modules.

    An implementation is a class built from the module positions (n, 3) m (structure frame,
    mass-centre origin) -- a bounded one also from a keyword ``priority``
    (:class:`~.priority.Priority`, what to keep first of a demand out of reach) --, raising
    :class:`UnderActuatedError` when W has rank < 6; it is registered by name in
    :data:`modquad_ctrl.allocators.ALLOCATORS`.

    Attributes
    ----------
    method : the registry name (the ``allocation`` parameter value).
    bounded : True when ``allocate`` keeps every |F_i| <= limits_i; False when it ignores the
        limits (the simulator then saturates the thrust).
    positions, matrix, pseudo_inverse : d_i (n, 3) m; W (6, 3n); pinv(W) (3n, 6).
    """

    method: ClassVar[str]
    bounded: ClassVar[bool]

    @property
    def positions(self) -> FloatArray:
        """(n, 3) d_i, m."""
        ...

    @property
    def matrix(self) -> FloatArray:
        """(6, 3n) W."""
        ...

    @property
    def pseudo_inverse(self) -> FloatArray:
        """(3n, 6) pinv(W)."""
        ...

    @property
    def n(self) -> int:
        """Number of modules."""
        ...

    def allocate(
        self,
        wrench: npt.ArrayLike,
        limits: npt.ArrayLike,
        warm_start: FloatArray | None = None,
        up: npt.ArrayLike | None = None,
        previous: AllocationResult | None = None,
    ) -> AllocationResult:
        """Module forces for ``wrench`` (6,) [force N; torque N m] (structure frame, about the
        mass centre) with the per-module limits (n,) N; ``warm_start`` is the ``multiplier`` of
        the previous exact result (or None); ``up`` (3,) the world vertical in the structure
        frame, R^T e_z (None: structure z), which a priority ranks the weight support along;
        ``previous`` the method's previous result (its other warm starts), or None.
        """
        ...


ZERO_WRENCH = np.zeros(6)
ZERO_WRENCH.setflags(write=False)
#: The multiplier of a result without a dual solve (no warm start to give).
NO_MULTIPLIER = np.full(6, np.nan)
NO_MULTIPLIER.setflags(write=False)


@dataclass(frozen=True, eq=False)
class MinNormAllocator:
    """Minimum-norm allocation of a structure's wrench to its module forces (``min_norm``).

    Attributes
    ----------
    positions : (n, 3) d_i, m, structure frame.
    matrix : (6, 3n) W (derived).
    pseudo_inverse : (3n, 6) pinv(W) (derived).
    singular_values : (6,) of W, descending (derived).
    """

    method: ClassVar[str] = "min_norm"
    bounded: ClassVar[bool] = False

    positions: FloatArray
    matrix: FloatArray = field(init=False, repr=False)
    pseudo_inverse: FloatArray = field(init=False, repr=False)
    singular_values: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        positions = np.array(self.positions, dtype=np.float64)
        if (
            positions.ndim != 2
            or positions.shape[1] != 3
            or positions.shape[0] < 1
            or not np.all(np.isfinite(positions))
        ):
            raise AllocationError(
                f"positions must be a finite (n, 3) array, got shape {positions.shape}"
            )
        matrix = allocation_matrix(positions)
        sigma = np.linalg.svd(matrix, compute_uv=False)
        if sigma[-1] <= RANK_TOLERANCE * sigma[0]:
            rank = int(np.count_nonzero(sigma > RANK_TOLERANCE * sigma[0]))
            raise UnderActuatedError(
                f"the allocation matrix has rank {rank} < 6: "
                f"the {positions.shape[0]} modules are collinear, "
                "so the structure cannot produce a torque about their line"
            )
        for name, value in (
            ("positions", positions),
            ("matrix", matrix),
            ("pseudo_inverse", np.linalg.pinv(matrix)),
            ("singular_values", sigma),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_structure(cls, structure: FlightStructure) -> MinNormAllocator:
        """The allocator of a structure's module positions."""
        return cls(structure.positions)

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.positions.shape[0]

    def forces(self, wrench: npt.ArrayLike) -> FloatArray:
        """Module forces (n, 3), N, structure frame, of minimum sum |F_i|^2 with W F = wrench.

        ``wrench``: (6,) [force N; torque N m], structure frame, about the mass centre.
        """
        return (self.pseudo_inverse @ check_wrench(wrench)).reshape(self.n, 3)

    def allocate(
        self,
        wrench: npt.ArrayLike,
        limits: npt.ArrayLike,
        warm_start: FloatArray | None = None,
        up: npt.ArrayLike | None = None,
        previous: AllocationResult | None = None,
    ) -> AllocationResult:
        """The minimum-norm forces of :meth:`forces` whatever the ``limits`` (exact: W F = u;
        the warm starts and ``up`` do not matter to it).
        """
        u = check_wrench(wrench)
        forces = (self.pseudo_inverse @ u).reshape(self.n, 3)
        return AllocationResult(
            forces, u.copy(), ZERO_WRENCH, AllocationStatus.EXACT, 1.0, 0, NO_MULTIPLIER
        )


def check_wrench(wrench: npt.ArrayLike) -> FloatArray:
    """``wrench`` as a (6,) float array; raises AllocationError unless 6 finite numbers."""
    u = np.asarray(wrench, dtype=np.float64)
    if u.shape != (6,) or not np.all(np.isfinite(u)):
        raise AllocationError(f"a wrench must be 6 finite numbers, got shape {u.shape}")
    return u


def inverse_kinematics(
    forces: npt.ArrayLike,
    previous: npt.ArrayLike | None = None,
    zero_thrust: float = 1e-9,
    singular_cos: float = 1e-6,
) -> FloatArray:
    """Actuator commands (n, 3) realising module forces.

    Columns: tilt alpha rad, twist beta rad, thrust T N.

    F_i = [sin b, -sin a cos b, cos a cos b] T has two solutions for T = |F_i| > 0: (a, b) with
    b = atan2(F_x, hypot(F_y, F_z)) in [-pi/2, pi/2], a = atan2(-F_y, F_z), and (a + pi, pi - b)
    (the gimbal has no angle limits). With ``previous`` angles the one nearer to them is taken
    (sum of the angle distances modulo 2 pi), so a module never swings the long way round; angles
    are returned wrapped to [-pi, pi). Without ``previous`` the first solution is taken
    (cos b >= 0).
    A module with |F_i| <= ``zero_thrust`` N keeps its previous angles at T = 0 (0 when None); one
    with |cos b| <= ``singular_cos`` (F along +-x, where a is undefined) keeps its previous tilt a
    and takes the twist of the nearer solution for it.

    Parameters
    ----------
    forces : (n, 3) N, structure frame.
    previous : (n, 2 or 3) previous commands (only the angle columns are read), or None.
    zero_thrust : N.
    singular_cos : |cos b| below which the tilt is held.
    """
    f = np.asarray(forces, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 3 or not np.all(np.isfinite(f)):
        raise AllocationError(f"forces must be a finite (n, 3) array, got shape {f.shape}")
    thrust = np.linalg.norm(f, axis=1)
    lateral = np.hypot(f[:, 1], f[:, 2])
    # atan2(F_x, |(F_y, F_z)|) is asin(F_x / T) (cos b >= 0), without asin's loss of precision
    # near b = +-pi/2
    twist = np.arctan2(f[:, 0], lateral)
    tilt = np.arctan2(-f[:, 1], f[:, 2])
    if previous is None:
        keep = np.zeros((f.shape[0], 2))
        idle = thrust <= zero_thrust
    else:
        keep = np.asarray(previous, dtype=np.float64)
        if (
            keep.ndim != 2
            or keep.shape[0] != f.shape[0]
            or keep.shape[1] < 2
            or not np.all(np.isfinite(keep[:, :2]))
        ):
            raise AllocationError(
                f"previous must be finite (n, 2 or 3) with n = {f.shape[0]}, got shape "
                f"{keep.shape}"
            )
        idle = thrust <= zero_thrust
        singular = ~idle & (lateral <= singular_cos * thrust)
        # held tilt: (a_prev, b) realises F up to |cos b| T; pick b or pi - b nearer b_prev
        tilt = np.where(singular, keep[:, 0], tilt)
        other_tilt, other_twist = tilt + np.pi, np.pi - twist
        distance = np.abs(wrap_angle(tilt - keep[:, 0])) + np.abs(wrap_angle(twist - keep[:, 1]))
        other = np.abs(wrap_angle(other_tilt - keep[:, 0])) + np.abs(
            wrap_angle(other_twist - keep[:, 1])
        )
        flip = np.where(
            singular,
            np.abs(wrap_angle(other_twist - keep[:, 1])) < np.abs(wrap_angle(twist - keep[:, 1])),
            other < distance,
        )
        tilt = np.where(flip & ~singular, other_tilt, tilt)
        twist = np.where(flip, other_twist, twist)
    tilt, twist = wrap_angle(tilt), wrap_angle(twist)
    if np.any(idle):
        tilt = np.where(idle, keep[:, 0], tilt)
        twist = np.where(idle, keep[:, 1], twist)
        thrust = np.where(idle, 0.0, thrust)
    return np.column_stack([tilt, twist, thrust])


__all__ = [
    "NO_MULTIPLIER",
    "ZERO_WRENCH",
    "AllocationError",
    "AllocationResult",
    "AllocationStatus",
    "LevelResult",
    "Allocator",
    "MinNormAllocator",
    "RANK_TOLERANCE",
    "UnderActuatedError",
    "check_wrench",
    "inverse_kinematics",
]
