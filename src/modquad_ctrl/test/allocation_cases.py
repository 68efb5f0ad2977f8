"""Seeded generator of thrust-limited allocation cases (shared by the allocation tests and
``benchmarks/check_allocation_levels.py``).

Each case is a random over-actuated structure (n modules, random inventory and polyomino layout
of :mod:`modquad_common`), a random attitude (tilt up to 30 deg; the world vertical in the
structure frame is what the allocator is given), a demand near hover (world-z force 0.8-1.2 M g,
horizontal force and torque of random size, rotated into the structure frame) and limits
T = c T_max with the scale c set from the **gauges** of the demand's parts, computed by an
independent SOCP (clarabel, :func:`reference_socp.max_fraction_socp`): gamma(w) = the smallest
c with w reachable. The regimes (cycled, so every kind is covered on purpose):

* ``weight``: c below the gauge of the world-z force alone -- the weight cannot be carried;
* ``torque``: c between the gauge of the world-z force alone and that of (world-z force +
  torque) -- weight support fits, with the torque too it does not;
* ``lateral``: c between the gauge of (world-z force + torque) and that of the full demand --
  the lateral-limited stage;
* ``binding``: c between the full demand's gauge and where pinv(W) u fits -- reachable with
  limits binding.

:func:`line_case` is issue 15's 29 + 1 line (a 29-module line with one module beside its first,
0.4 m pitch, 3 kg and 40 N each, wrench [5, -3, M g, 20, 0, 5], level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from reference_socp import max_fraction_socp

from modquad_common.geometry import GRAVITY, quaternion_to_rotation
from modquad_common.module_model import Module, random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_ctrl.thrust_limited import ThrustLimitedAllocator
from modquad_ctrl.trajectories import euler_quaternion

REGIMES = ("weight", "torque", "lateral", "binding")
#: Demands scaled up by this before a gauge is measured (so the capped SOCP finds s* < 1).
_GAUGE_SCALE = 1e3


@dataclass(frozen=True, eq=False)
class AllocationCase:
    """One allocation problem.

    Attributes
    ----------
    name : e.g. "seed 3 case 7 (lateral, n = 12)".
    regime : one of :data:`REGIMES` (or "line").
    allocator : the structure's :class:`ThrustLimitedAllocator` (W, pinv(W)).
    limits : (n,) N, T_i.
    wrench : (6,) [N; N m], structure frame.
    up : (3,) the world vertical in the structure frame.
    weight : N, M g.
    gauges : c of ``limits`` = c T_max at which each part becomes reachable ("vertical",
        "upright" = vertical + torque, "full", "pinv"), and "scale", the c of the case.
    """

    name: str
    regime: str
    allocator: ThrustLimitedAllocator
    limits: np.ndarray
    wrench: np.ndarray
    up: np.ndarray
    weight: float
    gauges: dict[str, float]


def gauge(allocator: ThrustLimitedAllocator, limits: np.ndarray, wrench: np.ndarray) -> float:
    """The smallest c with ``wrench`` reachable under the limits c ``limits`` (clarabel)."""
    top = max_fraction_socp(
        allocator.matrix, limits, np.zeros(6), wrench * _GAUGE_SCALE, tolerance=1e-10
    )
    return 1.0 / (_GAUGE_SCALE * top)


def _structure(n: int, rng: np.random.Generator) -> FlightStructure:
    while True:
        structure = FlightStructure(random_inventory(n, rng, 0.4), random_layout(n, rng), 0.4)
        if structure.over_actuated:
            return structure


def random_cases(count: int, seed: int, sizes: tuple[int, int] = (4, 30)) -> list[AllocationCase]:
    """``count`` cases of the module docstring from ``np.random.default_rng(seed)``, regimes in
    turn, n uniform in ``sizes`` (inclusive).
    """
    rng = np.random.default_rng(seed)
    cases = []
    for index in range(count):
        regime = REGIMES[index % len(REGIMES)]
        n = int(rng.integers(sizes[0], sizes[1] + 1))
        structure = _structure(n, rng)
        allocator = ThrustLimitedAllocator(structure.positions)
        tilt = np.radians(30.0) * np.sqrt(rng.random())
        heading = rng.uniform(-np.pi, np.pi)
        rotation = quaternion_to_rotation(
            euler_quaternion(tilt * np.cos(heading), tilt * np.sin(heading), rng.uniform(-3, 3))
        )
        up = rotation.T @ np.array([0.0, 0.0, 1.0])
        weight = structure.total_mass * GRAVITY
        span = float(np.ptp(structure.positions[:, :2], axis=0).max()) + 0.4
        world_force = np.array(
            [*(0.3 * weight * rng.normal(size=2)), weight * rng.uniform(0.8, 1.2)]
        )
        torque = 0.08 * weight * span * rng.normal(size=3)
        force = rotation.T @ world_force
        wrench = np.concatenate([force, torque])
        vertical = np.concatenate([(force @ up) * up, np.zeros(3)])
        base = structure.max_thrusts
        g_vertical = gauge(allocator, base, vertical)
        g_upright = gauge(allocator, base, vertical + np.concatenate([np.zeros(3), torque]))
        g_full = gauge(allocator, base, wrench)
        peak = np.linalg.norm(allocator.forces(wrench), axis=1)
        g_pinv = float(np.max(peak / base))
        low, high = {
            "weight": (0.5 * g_vertical, g_vertical),
            "torque": (g_vertical, max(g_upright, g_vertical)),
            "lateral": (g_upright, max(g_full, g_upright)),
            "binding": (g_full, max(g_pinv, g_full)),
        }[regime]
        scale = low + rng.uniform(0.1, 0.9) * (high - low)
        cases.append(
            AllocationCase(
                f"seed {seed} case {index} ({regime}, n = {n})",
                regime,
                allocator,
                scale * base,
                wrench,
                up,
                weight,
                {
                    "vertical": g_vertical,
                    "upright": g_upright,
                    "full": g_full,
                    "pinv": g_pinv,
                    "scale": scale,
                },
            )
        )
    return cases


def line_case() -> AllocationCase:
    """Issue 15's 29 + 1 line, level, all 40 N (module docstring)."""
    modules = tuple(Module(f"m{i + 1}", 3.0, (0.07, 0.07, 0.0333), 40.0) for i in range(30))
    cells = np.array([[i, 0] for i in range(29)] + [[0, 1]])
    structure = FlightStructure(modules, cells, 0.4)
    weight = structure.total_mass * GRAVITY
    return AllocationCase(
        "29 + 1 line",
        "line",
        ThrustLimitedAllocator(structure.positions),
        structure.max_thrusts.copy(),
        np.array([5.0, -3.0, weight, 20.0, 0.0, 5.0]),
        np.array([0.0, 0.0, 1.0]),
        weight,
        {"scale": 1.0},
    )
