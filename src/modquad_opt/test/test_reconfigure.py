"""Re-planning from a current layout (issue 11): moves, Pareto front, passive modules, docking
sequence; checked against an independent brute force over every layout for n <= 7.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from polyomino_reference import fixed_polyominoes
import pytest

from modquad_common.geometry import GRAVITY
from modquad_common.inventory import Module
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_opt.model.fitness import (
    evaluate_cells,
    FitnessModel,
    hover_margins_cells,
    hover_thrusts_cells,
    structure_fitness,
)
from modquad_opt.model.layout_graph import articulation_points, is_connected
from modquad_opt.reconfigure.docking import docking_sequence
from modquad_opt.reconfigure.replan import (
    ReconfigurationError,
    reconfigure,
    ReconfigureSettings,
)

L = 0.4


def brute_force_front(current: FlightStructure, modules, hover=True) -> dict[int, float]:
    """Best fitness with at most K moves, for every K, over every labelled layout.

    Moves are counted as defined: common modules off their current cell under the best
    translation (every translation that puts some common module on its cell is tried; passive
    common modules must stay, so only translations keeping all of them are allowed).
    """
    n = len(modules)
    model = FitnessModel.from_modules(modules, current.module_size)
    where = {m.id: c for m, c in zip(current.modules, current.cells, strict=False)}
    common = np.array([m.id in where for m in modules])
    anchor = np.array([where.get(m.id, (0, 0)) for m in modules], dtype=np.int64)
    fixed = common & np.array([m.max_thrust == 0 for m in modules])
    perms = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
    best: dict[int, float] = {}
    for shape in fixed_polyominoes(n):
        layouts = shape[perms]  # (P, n, 2): module k at shape[perm[k]]
        fit = evaluate_cells(layouts, model).fitness
        idx = np.flatnonzero(common)
        moves = np.full(layouts.shape[0], n + 1) if idx.size else np.zeros(layouts.shape[0], int)
        # A cell (x, y) as the integer 1000 x + y: a translation adds a constant (|y| < 500).
        codes = layouts[..., 0] * 1000 + layouts[..., 1]
        home = anchor[:, 0] * 1000 + anchor[:, 1]
        # Every translation that puts some common module i on its current cell.
        for i in idx:
            placed = codes + (home[i] - codes[:, i])[:, None]
            off = (placed != home) & common  # (P, n)
            count = np.where(np.any(off & fixed, axis=-1), n + 1, off.sum(axis=-1))
            moves = np.minimum(moves, count)
        for k in np.unique(moves[np.isfinite(fit)]):
            if k > n:
                continue
            # Fittest first; the hover test only until the first feasible one.
            rows = np.flatnonzero((moves == k) & (fit > best.get(int(k), -np.inf)))
            for r in rows[np.argsort(-fit[rows])]:
                if not hover or hover_margins_cells(layouts[r], model)[0] >= 0.0:
                    best[int(k)] = float(fit[r])
                    break
    running, out = -np.inf, {}
    for k in range(n + 1):
        running = max(running, best.get(k, -np.inf))
        out[k] = running
    return out


def make_case(seed: int, n_current: int, removed: int = 0, added: int = 0, passive: int = 0):
    rng = np.random.default_rng(seed)
    modules = random_inventory(n_current + added, rng, L)
    current_modules = modules[:n_current]
    cells = random_layout(n_current, rng)
    current = FlightStructure(current_modules, cells, L)
    keep = list(current_modules)
    for k in sorted(rng.choice(n_current, size=removed, replace=False), reverse=True):
        del keep[k]
    for k in range(passive):
        keep[k] = dataclasses.replace(keep[k], max_thrust=0.0)
    return current, tuple(keep) + tuple(modules[n_current:])


CASES = [
    # (seed, current n, removed, added, passive)
    (1, 5, 0, 0, 0),
    (2, 6, 1, 0, 0),
    (3, 5, 0, 1, 0),
    (4, 7, 1, 0, 0),
    (5, 6, 1, 0, 1),
    (6, 7, 2, 1, 0),
    (7, 8, 1, 0, 0),
    # issue 17: two passive modules and a new one (a layout moving a passive module used to
    # enter the front: "c + 1 moves" fitted below n)
    (8, 6, 1, 1, 2),
    (11, 5, 0, 1, 2),
    (14, 5, 0, 1, 2),
    (10, 6, 0, 1, 2),
]


@pytest.mark.slow
@pytest.mark.parametrize("seed, n_current, removed, added, passive", CASES)
def test_replan_equals_brute_force_for_every_budget(seed, n_current, removed, added, passive):
    current, modules = make_case(seed, n_current, removed, added, passive)
    exact = brute_force_front(current, modules)
    assert np.isfinite(exact[len(modules)]), "a case with a front"
    result = reconfigure(current, modules, ReconfigureSettings(max_moves=len(modules)))
    feasible = [k for k in exact if np.isfinite(exact[k])]
    for point in result.front:
        assert point.fitness == pytest.approx(exact[point.moves], rel=1e-9, abs=1e-9)
    for k in range(result.front[0].moves):
        assert exact[k] == -np.inf, (k, exact[k])  # nothing this cheap exists
    for k in sorted({feasible[0], feasible[len(feasible) // 2], len(modules)}):
        chosen = reconfigure(
            current, modules, ReconfigureSettings(max_moves=k, pareto=False)
        ).chosen
        assert chosen.moves <= k
        assert chosen.fitness == pytest.approx(exact[k], rel=1e-9, abs=1e-9), k


def test_no_layout_keeping_the_passive_modules_in_place_is_an_error():
    # Two passive modules and a new one: no connected hover-feasible layout keeps both passive
    # modules on their cells (brute force), so the re-plan refuses instead of moving them.
    current, modules = make_case(9, 5, 0, 1, 2)
    assert not any(np.isfinite(v) for v in brute_force_front(current, modules).values())
    with pytest.raises(ReconfigurationError, match="no connected hover-feasible layout"):
        reconfigure(current, modules)


def test_removed_only_k0_keeps_the_current_layout_and_unlimited_reaches_scratch():
    current, _ = make_case(11, 12)
    cells = [tuple(c) for c in current.cells.tolist()]
    leaf = next(k for k, c in enumerate(cells) if c not in articulation_points(cells))
    modules = current.modules[:leaf] + current.modules[leaf + 1 :]
    rest = np.delete(current.cells, leaf, axis=0)
    result = reconfigure(current, modules, ReconfigureSettings(max_moves=0))
    assert result.chosen.moves == 0
    np.testing.assert_array_equal(result.chosen.cells, rest)
    assert result.sequence.steps[0].kind == "drop" and len(result.sequence.steps) == 1
    full = reconfigure(current, modules, ReconfigureSettings(max_moves=len(modules)))
    assert full.chosen.fitness >= full.scratch.fitness - 1e-9 * abs(full.scratch.fitness)


def test_pareto_front_is_monotone_and_covers_the_scratch_moves():
    current, modules = make_case(12, 20, removed=3, added=2)
    result = reconfigure(current, modules, ReconfigureSettings())
    moves = [p.moves for p in result.front]
    fitness = [p.fitness for p in result.front]
    assert moves == sorted(set(moves))
    assert all(b > a for a, b in zip(fitness, fitness[1:], strict=False))
    assert all(p.hover_margin >= 0.0 for p in result.front)
    assert result.front[-1].fitness >= result.scratch.fitness - 1e-9 * abs(result.scratch.fitness)
    for point in result.front:
        assert is_connected(map(tuple, point.cells.tolist()))
        assert len(set(map(tuple, point.cells.tolist()))) == len(modules)


def test_a_removed_articulation_module_makes_the_cut_off_part_move():
    # A plus with arms of three: removing the centre leaves four parts, so K = 0 is impossible.
    arms = [(0, 0)] + [(s * r, 0) for s in (1, -1) for r in (1, 2, 3)]
    arms += [(0, s * r) for s in (1, -1) for r in (1, 2, 3)]
    modules = random_inventory(len(arms), np.random.default_rng(3), L)
    current = FlightStructure(modules, np.array(arms), L)
    new = modules[1:]
    with pytest.raises(ReconfigurationError, match="moves at most 0"):
        reconfigure(current, new, ReconfigureSettings(max_moves=0))
    result = reconfigure(current, new, ReconfigureSettings())
    assert result.front[0].moves >= 1
    assert result.removed_ids == (modules[0].id,)
    for point in result.front:
        assert is_connected(map(tuple, point.cells.tolist()))
    _check_sequence(current, new, result)


def _check_sequence(current, new_modules, result):
    """Every step changes exactly one module and leaves a connected structure."""
    placed = {
        m.id: tuple(c) for m, c in zip(current.modules, current.cells.tolist(), strict=False)
    }
    target = {
        m.id: tuple(c) for m, c in zip(new_modules, result.chosen.cells.tolist(), strict=False)
    }
    for step in result.sequence.steps:
        before = dict(placed)
        if step.kind == "drop":
            assert step.module_id not in target
            del placed[step.module_id]
        else:
            rest = {c for i, c in placed.items() if i != step.module_id}
            assert is_connected(rest), step
            assert step.to_cell not in rest
            assert any(
                (step.to_cell[0] + dx, step.to_cell[1] + dy) in rest
                for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1))
            ), step
            if step.kind == "dock":
                assert step.module_id not in before
            placed[step.module_id] = step.to_cell
        changed = {i for i in set(before) | set(placed) if before.get(i) != placed.get(i)}
        assert changed == {step.module_id}
        assert is_connected(placed.values()), step
    assert placed == target
    sequence = result.sequence
    assert len(sequence.steps) >= sequence.lower_bound
    if len(sequence.steps) == sequence.lower_bound:
        assert sequence.minimal


@pytest.mark.parametrize("seed, removed, added", [(21, 2, 0), (22, 0, 3), (23, 5, 0), (24, 1, 1)])
def test_every_docking_step_moves_one_module_and_stays_connected(seed, removed, added):
    current, modules = make_case(seed, 16, removed=removed, added=added)
    unlimited = reconfigure(current, modules, ReconfigureSettings())
    _check_sequence(current, modules, unlimited)
    few = unlimited.front[0].moves + 1
    _check_sequence(
        current, modules, reconfigure(current, modules, ReconfigureSettings(max_moves=few))
    )


def test_exact_sequence_order_has_the_best_worst_margin_of_all_direct_orders():
    rng = np.random.default_rng(31)
    modules = random_inventory(10, rng, L)
    start = random_layout(10, rng)
    # A target reached by relocating four distinct modules once each: a direct order exists.
    cells = [tuple(c) for c in start.tolist()]
    moved: set[int] = set()
    while len(moved) < 4:
        k = int(rng.integers(10))
        if k in moved or cells[k] in articulation_points(cells):
            continue
        rest = cells[:k] + cells[k + 1 :]
        free = sorted(
            {(x + dx, y + dy) for x, y in rest for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1))}
            - set(cells)
        )
        cells[k] = free[int(rng.integers(len(free)))]
        moved.add(k)
    sequence = docking_sequence(modules, start, modules, np.array(cells), L)
    assert sequence.exact and sequence.minimal and len(sequence.steps) == sequence.lower_bound
    # Every order of the same steps that keeps the structure connected is no better.
    model = FitnessModel.from_modules(modules, L)
    best = -np.inf
    for order in itertools.permutations(sequence.steps):
        placed = {m.id: tuple(c) for m, c in zip(modules, start.tolist(), strict=False)}
        worst = np.inf
        for step in order:
            rest = {c for i, c in placed.items() if i != step.module_id}
            touches = any(
                (step.to_cell[0] + dx, step.to_cell[1] + dy) in rest
                for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1))
            )
            if not is_connected(rest) or step.to_cell in rest or not touches:
                worst = None
                break
            placed[step.module_id] = step.to_cell
            layout = np.array([placed[m.id] for m in modules])
            worst = min(worst, float(hover_margins_cells(layout[None], model)[0]))
        if worst is not None:
            best = max(best, worst)
    assert sequence.worst_margin == pytest.approx(best, rel=1e-12)


def test_two_modules_trading_cells_need_a_parking_step():
    # A 3 x 2 block; m0 and m1 trade cells: one of them must wait on a third cell.
    masses = [1.0, 5.0, 1.0, 1.0, 1.0, 2.0]
    modules = tuple(Module(f"m{k}", m, (0.05, 0.05, 0.03), 60.0) for k, m in enumerate(masses))
    current_cells = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]])
    target = current_cells.copy()
    target[[0, 1]] = target[[1, 0]]
    sequence = docking_sequence(modules, current_cells, modules, target, L)
    # A* proves that three steps are the fewest (the lower bound of one per module is 2).
    assert sequence.minimal and sequence.lower_bound == 2 and len(sequence.steps) == 3
    assert sum(s.parking for s in sequence.steps) == 1


def test_passive_module_fitness_uses_only_actuated_columns_of_d_bar():
    rng = np.random.default_rng(5)
    modules = list(random_inventory(8, rng, L))
    modules[2] = dataclasses.replace(modules[2], max_thrust=0.0)
    cells = random_layout(8, rng)
    structure = FlightStructure(tuple(modules), cells, L)
    # Independent: J_S of all modules, D_hat of the actuated ones only.
    d = structure.positions
    j_s = np.diag(structure.inertias.sum(axis=0)) + sum(
        m * (np.dot(p, p) * np.eye(3) - np.outer(p, p))
        for m, p in zip(structure.masses, d, strict=False)
    )
    cols = [
        np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
        for p in np.delete(d, 2, axis=0)
    ]
    sigma = np.linalg.svd(np.linalg.solve(j_s, np.hstack(cols)), compute_uv=False)
    expected = -sigma[0] / sigma[-1] - 1.0 / sigma[-1] ** 2
    model = FitnessModel.from_modules(modules, L)
    assert float(evaluate_cells(cells, model).fitness[0]) == pytest.approx(expected, rel=1e-10)
    assert structure_fitness(structure).fitness == pytest.approx(expected, rel=1e-10)
    thrusts = hover_thrusts_cells(cells, model)[0]
    assert thrusts[2] == 0.0
    # The actuated modules carry M g with zero torque about the mass centre.
    assert thrusts.sum() == pytest.approx(structure.total_mass * GRAVITY)
    np.testing.assert_allclose(thrusts @ d[:, :2], 0.0, atol=1e-9)
    np.testing.assert_allclose(structure_fitness(structure).hover_thrusts, thrusts, rtol=1e-9)


def test_passive_modules_stay_and_new_passive_modules_are_refused():
    current, modules = make_case(41, 14, removed=1, passive=2)
    result = reconfigure(current, modules, ReconfigureSettings())
    where = {m.id: tuple(c) for m, c in zip(current.modules, current.cells.tolist(), strict=False)}
    for m, c in zip(modules, result.chosen.cells.tolist(), strict=False):
        if m.max_thrust == 0.0:
            assert where[m.id] == tuple(c)
    assert all(
        s.module_id not in result.passive_ids or s.kind == "drop" for s in result.sequence.steps
    )
    ghost = Module("ghost", 2.0, (0.05, 0.05, 0.03), 0.0)
    with pytest.raises(ReconfigurationError, match="cannot fly in to dock"):
        reconfigure(current, modules + (ghost,), ReconfigureSettings())


def test_articulation_points_match_a_removal_check():
    rng = np.random.default_rng(8)
    for _ in range(30):
        cells = [tuple(c) for c in random_layout(int(rng.integers(3, 25)), rng).tolist()]
        expected = {c for c in cells if not is_connected(set(cells) - {c})}
        assert articulation_points(cells) == expected


def test_fault_report_makes_dead_modules_passive_or_drops_them():
    from modquad_opt.reconfigure.fault_replan import (
        dead_module_ids,
        FaultReplanError,
        passive_inventories,
    )

    current, _ = make_case(51, 10)
    dead = dead_module_ids(current, [0, 0, 3, 0, 1, 0, 0, 0, 0, 0], dead_code=3)
    assert dead == (current.modules[2].id,)
    carried, modules = passive_inventories(current, dead, drop=False)
    assert [m.max_thrust for m in carried.modules][2] == 0.0 and len(modules) == 10
    np.testing.assert_array_equal(carried.cells, current.cells)
    _, dropped = passive_inventories(current, dead, drop=True)
    assert [m.id for m in dropped] == [m.id for m in current.modules if m.id not in dead]
    with pytest.raises(FaultReplanError, match="not in the flying structure"):
        passive_inventories(current, ["nope"], drop=False)
    with pytest.raises(FaultReplanError, match="no dead module"):
        passive_inventories(current, [], drop=False)
    with pytest.raises(FaultReplanError, match="3 health codes"):
        dead_module_ids(current, [0, 0, 3], dead_code=3)
    result = reconfigure(carried, modules, ReconfigureSettings(max_moves=3))
    assert result.passive_ids == dead and result.chosen.moves <= 3


def test_cli_replans_from_a_plan_file(tmp_path, capsys):
    import json

    import yaml

    from modquad_common.inventory import module_to_dict
    from modquad_opt.cli import main

    current, modules = make_case(61, 12, removed=1, added=1)
    plan_file = tmp_path / "current.json"
    # A structure file of the current layout, as modquad-plan --output writes it.
    from modquad_opt.planner import plan, PlannerSettings
    from modquad_opt.structure_file import save_result

    result = plan(current.modules, PlannerSettings(seed=1))
    save_result(result, plan_file)
    inventory = tmp_path / "new.yaml"
    inventory.write_text(yaml.safe_dump({"modules": [module_to_dict(m) for m in modules]}))
    out = tmp_path / "replan.json"
    code = main(
        [
            str(inventory),
            "--from",
            str(plan_file),
            "--max-moves",
            "3",
            "--seed",
            "2",
            "--output",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "Pareto front" in text and "docking sequence" in text
    document = json.loads(out.read_text())
    section = document["reconfiguration"]
    assert section["moves"] <= 3 and section["max_moves"] == 3
    assert [p["moves"] for p in section["pareto_front"]] == sorted(
        {p["moves"] for p in section["pareto_front"]}
    )
    assert len(document["modules"]) == len(modules) and document["method"] == "reconfigure"
    with pytest.raises(SystemExit):
        main([str(inventory), "--max-moves", "3"])


# ---------------------------------------------------------------- issue 17: docking order

STEPS4 = ((1, 0), (0, 1), (-1, 0), (0, -1))


def _valid_step(placed: dict, kind: str, module_id: str, cell) -> bool:
    """The step rules of ``docking``, written again: the rest stays connected and non-empty, a
    move or dock lands on a free cell touching a module that stays.
    """
    rest = {c for i, c in placed.items() if i != module_id}
    if kind in ("drop", "move") and (not rest or not is_connected(rest)):
        return False
    if kind == "drop":
        return True
    return cell not in rest and any((cell[0] + dx, cell[1] + dy) in rest for dx, dy in STEPS4)


def _docking_case(seed: int):
    """A small current layout and a target of the new inventory (one removed module, maybe one
    new), overlapping in the current frame; both connected.
    """
    rng = np.random.default_rng(seed)
    n0 = int(rng.integers(4, 7))
    modules = list(random_inventory(n0 + 1, rng, L))
    current_modules = tuple(modules[:n0])
    current_cells = random_layout(n0, rng)
    removed = int(rng.integers(n0))
    target_modules = [m for k, m in enumerate(current_modules) if k != removed]
    if rng.random() < 0.5:
        target_modules.append(modules[n0])
    target_cells = random_layout(len(target_modules), rng)
    target_cells = target_cells - target_cells.mean(axis=0).round().astype(int)
    target_cells = target_cells + current_cells.mean(axis=0).round().astype(int)
    return current_modules, current_cells, tuple(target_modules), target_cells


def _reachable_within(current_modules, current_cells, target_modules, target_cells, steps):
    """Can the target be reached in at most ``steps`` steps (the step rules: drop a removed
    module, move a module of the target to any free cell, dock a new one at its target cell)?
    A depth-first search pruned by the admissible count of modules not yet right, written
    independently of the A* it checks.
    """
    start = {m.id: tuple(c) for m, c in zip(current_modules, current_cells.tolist(), strict=True)}
    goal = {m.id: tuple(c) for m, c in zip(target_modules, target_cells.tolist(), strict=True)}

    def wrong(placed):
        off = sum(1 for i, c in placed.items() if goal.get(i) != c)
        return off + sum(1 for i in goal if i not in placed)

    failed: set = set()

    def search(placed, left):
        if placed == goal:
            return True
        key = (frozenset(placed.items()), left)
        if key in failed or wrong(placed) > left:
            return False
        occupied = set(placed.values())
        moves = []
        for i, cell in placed.items():
            if i not in goal:
                moves.append(("drop", i, None))
                continue
            rest = occupied - {cell}
            border = {(x + dx, y + dy) for x, y in rest for dx, dy in STEPS4} - rest
            moves += [("move", i, c) for c in sorted(border) if c != cell]
        moves += [("dock", i, c) for i, c in goal.items() if i not in placed]
        for kind, i, cell in moves:
            if _valid_step(placed, kind, i, cell):
                after = dict(placed)
                if kind == "drop":
                    del after[i]
                else:
                    after[i] = cell
                if search(after, left - 1):
                    return True
        failed.add(key)
        return False

    return search(start, steps)


@pytest.mark.parametrize("seed", range(24))
def test_docking_order_over_drops_moves_and_docks_is_exact_and_minimal(seed):
    """Drops are ordered with the moves (a drop may wait); a direct order has the best worst
    margin of all direct orders; otherwise A* from the current layout has the fewest steps.
    """
    current_modules, current_cells, target_modules, target_cells = _docking_case(seed)
    sequence = docking_sequence(current_modules, current_cells, target_modules, target_cells, L)
    start = {m.id: tuple(c) for m, c in zip(current_modules, current_cells.tolist(), strict=True)}
    specs = {m.id: m for m in (*current_modules, *target_modules)}
    placed = dict(start)
    for step in sequence.steps:
        assert _valid_step(placed, step.kind, step.module_id, step.to_cell), step
        if step.kind == "drop":
            del placed[step.module_id]
        else:
            placed[step.module_id] = step.to_cell
    goal = {m.id: tuple(c) for m, c in zip(target_modules, target_cells.tolist(), strict=True)}
    assert placed == goal
    case = (current_modules, current_cells, target_modules, target_cells)
    if sequence.minimal:  # nothing shorter exists
        assert not _reachable_within(*case, len(sequence.steps) - 1)
    if _reachable_within(*case, sequence.lower_bound):
        assert sequence.exact  # a direct order exists: the programme must have found it
    if not sequence.exact:
        assert sequence.minimal  # <= 10 steps: A* must prove its length
        return
    # Every direct order (drops anywhere) that keeps the structure connected is no better.
    best = -np.inf
    for order in itertools.permutations(sequence.steps):
        placed = dict(start)
        worst = np.inf
        for step in order:
            if not _valid_step(placed, step.kind, step.module_id, step.to_cell):
                worst = None
                break
            if step.kind == "drop":
                del placed[step.module_id]
            else:
                placed[step.module_id] = step.to_cell
            ids = sorted(placed)
            model = FitnessModel.from_modules([specs[i] for i in ids], L)
            cells = np.array([placed[i] for i in ids])
            worst = min(worst, float(hover_margins_cells(cells[None], model)[0]))
        if worst is not None:
            best = max(best, worst)
    assert sequence.worst_margin == pytest.approx(best, rel=1e-12)


class ReadingClock:
    """A clock that advances ``step`` s at every reading: elapsed time counts polls, so a
    time-limit test is deterministic and independent of the machine.
    """

    def __init__(self, step: float) -> None:
        self.now, self.step, self.readings = 0.0, step, 0

    def __call__(self) -> float:
        self.now += self.step
        self.readings += 1
        return self.now


def test_every_stage_of_a_replan_keeps_to_the_time_limit():
    """Issue 17, item 2: the from-scratch optimizer gets its share of the limit (it used to run
    unbounded), the K scan and the docking order stop at theirs; the front then ends at the
    from-scratch layout, so it is more than K0.
    """
    current, modules = make_case(41, 40, removed=2, added=1)
    clock = ReadingClock(0.002)
    limit = 0.4
    result = reconfigure(
        current, modules, ReconfigureSettings(time_limit=limit), np.random.default_rng(0), clock
    )
    assert result.stopped_by == "time_limit"
    # past the limit only the greedy docking order runs, which never reads the clock
    assert result.wall_time <= limit + 40 * clock.step
    assert len(result.front) >= 2
    assert result.front[-1].moves >= result.front[0].moves
    _check_sequence(current, modules, result)


def test_a_layout_without_a_docking_order_falls_back_to_the_next_point_of_the_front(monkeypatch):
    """Issue 17: a 200-module re-plan under a 2 s limit answered "no connected order found"
    although the front held layouts of fewer moves whose order exists. The best layout within
    the move limit that has a docking order is chosen; none at all is a ReconfigurationError
    naming the front. Fails on the old code, which raised on the best layout's order alone.
    """
    from modquad_opt.reconfigure import replan
    from modquad_opt.reconfigure.docking import DockingSequenceError

    current, modules = make_case(12, 20, removed=3, added=2)
    reference = reconfigure(current, modules, ReconfigureSettings())
    assert len(reference.front) >= 2
    best = reference.front[-1].cells
    real = replan.docking_sequence

    def no_order_for_the_best(*args, **kwargs):
        if np.array_equal(args[3], best):
            raise DockingSequenceError("no connected order found within 9 steps")
        return real(*args, **kwargs)

    monkeypatch.setattr(replan, "docking_sequence", no_order_for_the_best)
    result = reconfigure(current, modules, ReconfigureSettings())
    assert result.chosen.moves == reference.front[-2].moves
    np.testing.assert_array_equal(result.chosen.cells, reference.front[-2].cells)
    assert len(result.front) == len(reference.front)  # the front itself is unchanged
    _check_sequence(current, modules, result)

    def never(*args, **kwargs):
        raise DockingSequenceError("no connected order found within 9 steps")

    monkeypatch.setattr(replan, "docking_sequence", never)
    with pytest.raises(ReconfigurationError, match="no docking order found for any of the"):
        reconfigure(current, modules, ReconfigureSettings())
