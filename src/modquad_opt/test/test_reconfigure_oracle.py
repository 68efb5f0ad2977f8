"""Oracles for the re-planner (issue 20): every docking step checked against the layout before
it (``from_cell``, ``to_cell``, the kind, the structure's fitness and hover margin after it),
and the local search -- the exact enumeration switched off -- compared with the brute force of
``test_reconfigure`` on small inventories.

Each test's docstring names the bug it was written to catch (checked by planting it).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_reconfigure import brute_force_front, CASES, L, make_case

from modquad_opt.errors import SettingsError
from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.model.layout_graph import is_connected
from modquad_opt.reconfigure.docking import docking_sequence
from modquad_opt.reconfigure.replan import (
    ReconfigurationError,
    reconfigure,
    ReconfigureSettings,
)

STEPS4 = ((1, 0), (0, 1), (-1, 0), (0, -1))


def structure_after(
    placed: dict, specs: dict, lambdas: tuple[float, float]
) -> tuple[float, float]:
    """Fitness and hover margin (N) of the modules ``placed`` (id -> cell), by the reference
    vectorised fitness on a model of just those modules (not the sequence's own scorer).
    """
    ids = sorted(placed)
    model = FitnessModel.from_modules([specs[i] for i in ids], L, *lambdas)
    cells = np.array([placed[i] for i in ids])[None]
    return float(evaluate_cells(cells, model).fitness[0]), float(
        hover_margins_cells(cells, model)[0]
    )


def check_steps(current_modules, current_cells, target_modules, target_cells, sequence, lambdas):
    """Replay ``sequence`` from the current layout; every field of every step is checked against
    the layout before it, and the end is the target.
    """
    placed = {m.id: tuple(c) for m, c in zip(current_modules, current_cells.tolist(), strict=True)}
    target = {m.id: tuple(c) for m, c in zip(target_modules, target_cells.tolist(), strict=True)}
    specs = {m.id: m for m in current_modules}
    specs.update({m.id: m for m in target_modules})
    differing = sum(1 for i in placed if target.get(i) != placed[i])
    differing += sum(1 for i in target if i not in placed)
    assert sequence.lower_bound == differing
    fitness, margin = structure_after(placed, specs, lambdas)
    assert sequence.start_fitness == pytest.approx(fitness, rel=1e-9)
    assert sequence.start_margin == pytest.approx(margin, rel=1e-9, abs=1e-9)
    for number, step in enumerate(sequence.steps, 1):
        where = (number, step)
        rest = {c for i, c in placed.items() if i != step.module_id}
        if step.kind == "drop":
            assert step.module_id in placed and step.module_id not in target, where
            assert step.from_cell == placed[step.module_id] and step.to_cell is None, where
            assert not step.parking, where
            del placed[step.module_id]
        else:
            assert step.kind in ("move", "dock"), where
            assert step.module_id in target, where
            if step.kind == "move":
                assert step.from_cell == placed[step.module_id], where
            else:
                assert step.module_id not in placed and step.from_cell is None, where
            assert step.to_cell not in rest and step.to_cell != step.from_cell, where
            assert any((step.to_cell[0] + dx, step.to_cell[1] + dy) in rest for dx, dy in STEPS4)
            assert step.parking == (step.to_cell != target[step.module_id]), where
            assert not specs[step.module_id].passive, where  # a passive module never flies
            placed[step.module_id] = step.to_cell
        assert is_connected(rest) and is_connected(placed.values()), where
        fitness, margin = structure_after(placed, specs, lambdas)
        assert step.fitness == pytest.approx(fitness, rel=1e-9), where
        if np.isfinite(margin) and step.over_actuated:
            assert step.hover_margin == pytest.approx(margin, rel=1e-9, abs=1e-9), where
        assert step.hover_feasible == (step.over_actuated and step.hover_margin >= 0.0), where
    assert placed == target
    assert len(sequence.steps) >= sequence.lower_bound
    if len(sequence.steps) == sequence.lower_bound:
        assert sequence.minimal and not any(step.parking for step in sequence.steps)


@pytest.mark.parametrize(
    "seed, n_current, removed, added",
    [(21, 9, 2, 0), (22, 8, 0, 3), (23, 10, 4, 0), (24, 9, 1, 1), (25, 12, 2, 2)],
)
def test_every_step_of_a_replan_starts_where_its_module_is(seed, n_current, removed, added):
    """Catches a step whose ``from_cell`` is not the module's cell before it (e.g. its target
    or its start cell of the whole sequence reported after a parking step), a ``to_cell``
    that is occupied or detached, a wrong kind or parking flag, and a step's fitness or hover
    margin that is not the structure's after it (e.g. the scorer's cache keyed on the wrong
    layout): every step is replayed from the current layout and recomputed.
    """
    current, modules = make_case(seed, n_current, removed=removed, added=added)
    settings = ReconfigureSettings()
    lambdas = (settings.lambda1, settings.lambda2)
    for max_moves in (None, 1):
        try:
            result = reconfigure(current, modules, ReconfigureSettings(max_moves=max_moves))
        except ReconfigurationError:  # a budget of one move may have no feasible layout
            assert max_moves is not None
            continue
        check_steps(
            current.modules, current.cells, modules, result.chosen.cells, result.sequence, lambdas
        )


def test_trading_cells_replays_with_its_parking_step():
    """Catches the parking step's ``from_cell`` / ``to_cell`` or the move after it misreported
    (the parked module then starts from its parking cell, not from where it began): two modules
    of a 3 x 2 block trade cells.
    """
    from modquad_common.inventory import Module

    masses = [1.0, 5.0, 1.0, 1.0, 1.0, 2.0]
    modules = tuple(Module(f"m{k}", m, (0.05, 0.05, 0.03), 60.0) for k, m in enumerate(masses))
    cells = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]])
    target = cells.copy()
    target[[0, 1]] = target[[1, 0]]
    sequence = docking_sequence(modules, cells, modules, target, L)
    assert sum(step.parking for step in sequence.steps) == 1
    check_steps(modules, cells, modules, target, sequence, (1.0, 1.0))


SMALL = [case for case in CASES if case[1] - case[2] + case[3] <= 7]


@pytest.mark.slow
@pytest.mark.parametrize("seed, n_current, removed, added, passive", SMALL)
def test_the_local_search_never_beats_the_brute_force_and_finds_its_best(
    seed, n_current, removed, added, passive
):
    """Catches the search path (``exact_max_modules=0``: what every inventory of more than
    EXACT_MAX_MODULES modules gets) miscounting moves or fitness -- a front point better than
    the brute force allows with its moves -- or missing the best layout; also checks the front
    is monotone and each point's moves are those of its cells.

    What the search does not guarantee, so the test bounds it instead of pinning it: the fewest
    moves of its front (K0, from the start construction) can be above the true fewest, and a
    budget between K0 and the optimum's moves can get a layout below the best there (an
    iterated steepest ascent, not an enumeration). On these cases (2026-12-24, issue 17's
    replan.py): K0 is 2 for a true 1 (seed 5) and 3 for a true 1 (seed 6); the layouts of
    budget 2 (seed 2), 1 (seed 11) and 2-3 (seed 10) are below the brute force's.
    """
    current, modules = make_case(seed, n_current, removed, added, passive)
    exact = brute_force_front(current, modules)
    n = len(modules)
    result = reconfigure(current, modules, ReconfigureSettings(max_moves=n, exact_max_modules=0))
    where = {m.id: tuple(c) for m, c in zip(current.modules, current.cells.tolist(), strict=True)}
    fittest = max(v for v in exact.values() if np.isfinite(v))
    for point in result.front:
        cells = [tuple(c) for c in point.cells.tolist()]
        moved = sum(
            1 for m, c in zip(modules, cells, strict=True) if m.id in where and where[m.id] != c
        )
        assert moved <= point.moves <= point.max_moves
        best = exact[point.moves]
        assert point.fitness <= best + 1e-9 * max(1.0, abs(best)), (point.moves, best)
        assert point.hover_margin >= 0.0
    fitness = [p.fitness for p in result.front]
    assert fitness == sorted(fitness) and len(set(fitness)) == len(fitness)
    moves = [p.moves for p in result.front]
    assert moves == sorted(moves)
    assert result.chosen.fitness == pytest.approx(fittest, rel=1e-9)
    true_k0 = min(k for k, v in exact.items() if np.isfinite(v))
    assert result.front[0].moves >= true_k0


def test_reconfigure_settings_refuse_bad_numbers_and_booleans():
    """Catches the settings' checks skipped (``max_moves`` and the integer settings) and the
    numbers left unchecked (issue 20, booleans refused for every numeric field: ``time_limit=
    True`` was taken as 1 s, ``lambda1=nan`` or ``lambda2=True`` reached the fitness): each
    bad value is refused by name; the ends of each range pass.
    """
    ReconfigureSettings(max_moves=0, stall_kicks=0, kick_size=1, exact_max_modules=0)
    ReconfigureSettings(max_moves=None, lambda1=0.0, lambda2=1e6, time_limit=86400.0)
    bad = [
        ("max_moves", -1, "max_moves must be >= 0"),
        ("max_moves", True, "max_moves must be >= 0"),
        ("stall_kicks", -1, "stall_kicks must be an integer >= 0"),
        ("stall_kicks", False, "stall_kicks must be an integer >= 0"),
        ("kick_size", 0, "kick_size must be an integer >= 1"),
        ("kick_size", 1.5, "kick_size must be an integer >= 1"),
        ("exact_max_modules", -1, "exact_max_modules must be an integer >= 0"),
        ("exact_max_modules", True, "exact_max_modules must be an integer >= 0"),
    ]
    for field in ("lambda1", "lambda2", "time_limit"):
        bad += [
            (field, True, f"{field} must be a number"),
            (field, False, f"{field} must be a number"),
            (field, float("nan"), f"{field} must be finite"),
            (field, -1.0, f"{field} must be in"),
            (field, 1e300, f"{field} must be in"),
        ]
    for field, value, message in bad:
        with pytest.raises(SettingsError, match=message):
            ReconfigureSettings(**{field: value})
