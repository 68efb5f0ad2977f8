"""Force-decomposition allocation and the module inverse kinematics (paper Sec. III-D).

The body wrench u = [force; torque] (structure frame, N and N m about the mass centre) is linear
in the stacked module forces F = (F_1, ..., F_n) (structure frame, N):

    u = W F,   W = [I ... I; [d_1]x ... [d_n]x]
    (6 x 3n, :func:`modquad_opt.structure.allocation_matrix`)

so any wrench of a full-rank structure is produced by the minimum-norm forces F = pinv(W) u
(minimum sum |F_i|^2, the thrust-energy measure of the paper). W has rank 6 exactly when the
modules are not collinear; a collinear structure cannot make a torque about its own line and
raises :class:`UnderActuatedError`.

Each module then realises its force with tilt alpha, twist beta and thrust T >= 0 (DESIGN.md):
F_i = [sin b, -sin a cos b, cos a cos b] T, inverted by :func:`inverse_kinematics`.

:meth:`Allocator.forces` applies no thrust bounds (``allocation: min_norm``; the simulator then
saturates T at the module). :meth:`Allocator.limited` solves the thrust-limited problem (one
second-order cone |F_i| <= T_max,i per module, :mod:`.limited`, with the lexicographic priority of
:mod:`.priority` when the wrench is out of reach; ``allocation: thrust_limited``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_opt.structure import allocation_matrix, FlightStructure
from modquad_sim.actuators import wrap_angle

from .limited import LimitedResult
from .priority import allocate_limited, DEFAULT_ORDER, PRIORITY_MARGIN

FloatArray = npt.NDArray[np.float64]

#: Relative singular-value tolerance of the rank test (sigma_min / sigma_max below it = deficient).
RANK_TOLERANCE = 1e-9


class AllocationError(ModquadError):
    """A wrench cannot be allocated (non-finite or wrongly sized input)."""


class UnderActuatedError(AllocationError):
    """The allocation matrix W has rank < 6 (collinear modules): not every wrench is reachable."""


@dataclass(frozen=True, eq=False)
class Allocator:
    """Minimum-norm allocation of a structure's wrench to its module forces.

    Attributes
    ----------
    positions : (n, 3) d_i, m, structure frame.
    matrix : (6, 3n) W (derived).
    pseudo_inverse : (3n, 6) pinv(W) (derived).
    singular_values : (6,) of W, descending (derived).
    """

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
    def from_structure(cls, structure: FlightStructure) -> Allocator:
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
        u = np.asarray(wrench, dtype=np.float64)
        if u.shape != (6,) or not np.all(np.isfinite(u)):
            raise AllocationError(f"a wrench must be 6 finite numbers, got shape {u.shape}")
        return (self.pseudo_inverse @ u).reshape(self.n, 3)

    def limited(
        self,
        wrench: npt.ArrayLike,
        limits: npt.ArrayLike,
        warm_start: FloatArray | None = None,
        up: npt.ArrayLike | None = None,
        order: str = DEFAULT_ORDER,
        margin: float = PRIORITY_MARGIN,
        previous: LimitedResult | None = None,
    ) -> LimitedResult:
        """Module forces of minimum sum |F_i|^2 with W F = wrench and |F_i| <= limits_i (n,) N, or
        the lexicographic reachable wrench of ``order`` (:func:`.priority.allocate_limited`;
        ``up`` (3,) the world vertical in the structure frame, None = structure z; ``previous``
        the last lexicographic result, whose stages warm-start these).
        """
        u = np.asarray(wrench, dtype=np.float64)
        if u.shape != (6,) or not np.all(np.isfinite(u)):
            raise AllocationError(f"a wrench must be 6 finite numbers, got shape {u.shape}")
        t = np.asarray(limits, dtype=np.float64)
        if t.shape != (self.n,) or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise AllocationError(f"limits must be {self.n} finite thrusts >= 0 N, got {t!r}")
        return allocate_limited(
            self.matrix, self.pseudo_inverse, t, u, warm_start, up, order, margin, previous
        )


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
    "AllocationError",
    "Allocator",
    "RANK_TOLERANCE",
    "UnderActuatedError",
    "inverse_kinematics",
]
