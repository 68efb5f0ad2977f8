"""The default optimizer on the small inventories real labs fly (issue 7 item 2: n = 3 failed
11 % of seeds with LinAlgError / DisconnectedStructureError / IndexError from disconnected
restart layouts). benchmarks/bench_robustness_planner.py sweep runs all 1,000 seeds per n.
"""

from __future__ import annotations

import numpy as np
import pytest

from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_opt.errors import InfeasibleHoverError
from modquad_opt.model.compact_layouts import grow_edge_connected, random_compact_layout
from modquad_opt.model.layout_graph import as_cells, is_connected
from modquad_opt.planner import plan, PlannerSettings

#: Seeds per n here (a few hundred); the benchmark sweep runs 1,000.
SEEDS = 200


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4, 5])
def test_default_optimizer_plans_every_seed_of_small_inventories(n):
    failures = []
    for seed in range(SEEDS):
        modules = random_inventory(n, np.random.default_rng(seed), 0.4)
        try:
            result = plan(modules, PlannerSettings(method="default", seed=seed))
        except InfeasibleHoverError:
            # Acceptable only when no layout at all can hover.
            with pytest.raises(InfeasibleHoverError):
                plan(modules, PlannerSettings(method="exhaustive", seed=0))
            continue
        except Exception as error:  # collected so the test names every failing seed
            failures.append((seed, f"{type(error).__name__}: {error}"))
            continue
        if not (result.structure.over_actuated and np.isfinite(result.fitness)):
            failures.append((seed, "not over-actuated"))
    assert failures == []


@pytest.mark.parametrize("seed", [2, 5, 33])
def test_first_three_case1_modules_with_the_reported_seeds(seed):
    result = plan(load_inventory("case1")[:3], PlannerSettings(method="default", seed=seed))
    assert result.structure.over_actuated and np.isfinite(result.fitness)


def test_restart_layouts_are_always_edge_connected():
    rng = np.random.default_rng(0)
    for n in range(1, 40):
        for _ in range(100):
            cells = random_compact_layout(np.linspace(1.0, 5.5, n), rng)
            assert is_connected(as_cells(cells)) and len({tuple(c) for c in cells.tolist()}) == n


def test_growth_keeps_the_smallest_keys_when_they_are_connected():
    pool = np.array([(x, y) for x in range(-3, 4) for y in range(-3, 4)])
    keys = (pool**2).sum(axis=1) + 0.01 * np.arange(len(pool))
    grown = grow_edge_connected(pool, keys, 5)
    smallest = pool[np.argsort(keys)[:5]]
    assert {tuple(c) for c in grown.tolist()} == {tuple(c) for c in smallest.tolist()}
    diagonal = np.where(np.abs(pool[:, 0] - pool[:, 1]) == 0, 0.0, 10.0) + 0.01 * np.arange(
        len(pool)
    )
    grown = grow_edge_connected(pool, diagonal, 3)  # the three smallest keys lie on a diagonal
    assert is_connected(as_cells(grown))
    assert not is_connected(as_cells(pool[np.argsort(diagonal)[:3]]))
