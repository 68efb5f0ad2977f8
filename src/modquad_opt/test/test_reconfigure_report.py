"""Re-planning report: the from-scratch reference keeps passive modules in place, the real
evaluation count reaches the PlanResult, errors name what was asked for, defaults are built
per call.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_opt.planner import PlannerSettings
from modquad_opt.reconfigure.replan import (
    ReconfigurationError,
    reconfigure,
    ReconfigureSettings,
)
from modquad_opt.reconfigure.report import plan_result

L = 0.4


def make_case(seed: int, n_current: int, removed: int = 0, passive: int = 0):
    rng = np.random.default_rng(seed)
    modules = random_inventory(n_current, rng, L)
    current = FlightStructure(modules, random_layout(n_current, rng), L)
    keep = list(modules)
    for k in sorted(rng.choice(n_current, size=removed, replace=False), reverse=True):
        del keep[k]
    for k in range(passive):
        keep[k] = dataclasses.replace(keep[k], max_thrust=0.0)
    return current, tuple(keep)


def passive_rows_in_place(result) -> bool:
    where = {
        m.id: tuple(c)
        for m, c in zip(result.current.modules, result.current.cells.tolist(), strict=True)
    }
    return all(
        where[m.id] == tuple(c)
        for m, c in zip(result.modules, result.scratch.cells.tolist(), strict=True)
        if m.passive
    )


@pytest.mark.parametrize("seed, n, removed, passive", [(5, 6, 1, 1), (41, 14, 1, 2)])
def test_scratch_reference_keeps_passive_modules_in_place_and_is_reachable(
    seed, n, removed, passive
):
    current, modules = make_case(seed, n, removed, passive)
    result = reconfigure(current, modules, ReconfigureSettings())
    assert passive_rows_in_place(result)
    # Reachable: the reference is a point of the front (the best one, with the fewest moves).
    assert any(
        p.moves == result.scratch.moves and p.fitness == result.scratch.fitness
        for p in result.front
    )
    assert result.scratch.fitness == max(p.fitness for p in result.front)


@pytest.mark.parametrize("seed, n, removed", [(2, 6, 1), (12, 14, 2)])
def test_plan_result_reports_the_layouts_the_re_planner_scored(seed, n, removed):
    current, modules = make_case(seed, n, removed)
    result = reconfigure(current, modules, ReconfigureSettings())
    # Every path scores at least the front's layouts and, exactly, all n! assignments of a shape.
    assert result.evaluations >= len(result.front)
    if len(modules) <= ReconfigureSettings().exact_max_modules:
        assert result.evaluations >= int(np.prod(np.arange(1, len(modules) + 1)))
    planned = plan_result(result, PlannerSettings(module_size=L, seed=0), 0)
    assert planned.evaluations == result.evaluations > 0
    assert planned.settings.method == "reconfigure"


def test_budget_error_names_over_actuated_when_hover_is_not_required():
    arms = [(0, 0)] + [(s * r, 0) for s in (1, -1) for r in (1, 2, 3)]
    arms += [(0, s * r) for s in (1, -1) for r in (1, 2, 3)]
    modules = random_inventory(len(arms), np.random.default_rng(3), L)
    current = FlightStructure(modules, np.array(arms), L)
    settings = ReconfigureSettings(max_moves=0, hover_constraint=False)
    expected = "over-actuated layout moves at most 0"
    with pytest.raises(ReconfigurationError, match=expected) as error:
        reconfigure(current, modules[1:], settings)
    assert "hover-feasible" not in str(error.value)
    with pytest.raises(ReconfigurationError, match="hover-feasible layout moves at most 0"):
        reconfigure(current, modules[1:], dataclasses.replace(settings, hover_constraint=True))


def test_settings_default_is_built_per_call():
    assert inspect.signature(reconfigure).parameters["settings"].default is None
    current, modules = make_case(2, 6, 1)
    default = reconfigure(current, modules)
    explicit = reconfigure(current, modules, ReconfigureSettings())
    assert default.chosen.fitness == explicit.chosen.fitness
