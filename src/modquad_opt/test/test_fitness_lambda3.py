"""The lambda3 hover-energy term (issue 10): vectorised closed form against a plain per-structure
pinv(W) computation, lambda3 = 0 is the paper's fitness bit for bit, and every optimizer and
entry point carries it.
"""

import numpy as np
import pytest

from modquad_common.geometry import GRAVITY
from modquad_common.inventory import Module
from modquad_common.structure import (
    allocation_matrix,
    FlightStructure,
    is_collinear,
    positions_from_cells,
    random_layout,
)
from modquad_opt.cli import build_parser
from modquad_opt.errors import SettingsError
from modquad_opt.model.fitness import (
    evaluate_cells,
    evaluate_positions,
    FitnessModel,
    hover_energy_from_moments,
    structure_fitness,
)
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.search.exhaustive import shape_fitness


def heterogeneous(n, rng):
    return tuple(
        Module(f"m{k}", float(rng.uniform(1, 5.5)), tuple(rng.uniform(0.02, 0.3, 3)), 60.0)
        for k in range(n)
    )


def plain_hover_energy(positions, total_mass):
    """Independent reference: pinv of the (6, 3n) allocation matrix applied to the hover wrench."""
    wrench = np.array([0.0, 0.0, total_mass * GRAVITY, 0.0, 0.0, 0.0])
    forces = np.linalg.pinv(allocation_matrix(positions)) @ wrench
    return float(forces @ forces)


@pytest.mark.parametrize("n", [3, 5, 9, 30])
def test_vectorised_lambda3_term_equals_plain_pinv_to_1e9(n):
    rng = np.random.default_rng(100 + n)
    modules = heterogeneous(n, rng)
    lambda3 = 0.37
    base = FitnessModel.from_modules(modules, lambda1=0.8, lambda2=1.1)
    model = FitnessModel.from_modules(modules, lambda1=0.8, lambda2=1.1, lambda3=lambda3)
    pop = np.stack([random_layout(n, rng)[rng.permutation(n)] for _ in range(60)])
    with_term = evaluate_cells(pop, model).fitness
    without = evaluate_cells(pop, base).fitness
    from_positions = evaluate_positions(
        positions_from_cells(pop, model.masses, model.module_size), model
    ).fitness
    checked = 0
    for k, cells in enumerate(pop):
        if is_collinear(cells):
            assert with_term[k] == -np.inf
            continue
        structure = FlightStructure(modules, cells, model.module_size)
        energy = plain_hover_energy(structure.positions, structure.total_mass)
        assert abs((without[k] - with_term[k]) / lambda3 - energy) <= 1e-9 * energy
        reference = structure_fitness(structure, 0.8, 1.1, lambda3).fitness
        assert abs(with_term[k] - reference) <= 1e-9 * abs(reference)
        assert abs(from_positions[k] - reference) <= 1e-9 * abs(reference)
        checked += 1
    assert checked > 0


def test_hover_energy_closed_form_on_a_hand_computed_layout():
    # Four equal 1 kg modules in an L: cells (0,0), (1,0), (2,0), (0,1), l = 1 m. Mass centre
    # (0.75, 0.25); forces f = a + b x + c y with sum f = 4 g, sum f x = sum f y = 0.
    cells = np.array([[0, 0], [1, 0], [2, 0], [0, 1]])
    modules = tuple(Module(f"m{k}", 1.0, (0.1, 0.1, 0.1), 60.0) for k in range(4))
    x = cells[:, 0] - 0.75
    y = cells[:, 1] - 0.25
    basis = np.stack([np.ones(4), x, y])
    coef = np.linalg.solve(basis @ basis.T, [4 * GRAVITY, 0.0, 0.0])
    forces = coef @ basis
    energy = hover_energy_from_moments(x.sum(), y.sum(), x @ x, y @ y, x @ y, 4, 4.0)
    assert energy == pytest.approx(forces @ forces, rel=1e-12)
    structure = FlightStructure(modules, cells, 1.0)
    assert energy == pytest.approx(plain_hover_energy(structure.positions, 4.0), rel=1e-12)
    # equal masses: the module centroid is the mass centre, so each module carries its weight
    assert forces == pytest.approx(np.full(4, GRAVITY))


def test_lambda3_zero_reproduces_the_paper_fitness_exactly():
    rng = np.random.default_rng(7)
    modules = heterogeneous(12, rng)
    pop = np.stack([random_layout(12, rng)[rng.permutation(12)] for _ in range(100)])
    old = FitnessModel.from_modules(modules)  # lambda3 left at its default
    zero = FitnessModel.from_modules(modules, lambda3=0.0)
    assert np.array_equal(evaluate_cells(pop, old).fitness, evaluate_cells(pop, zero).fitness)
    result_default = plan(modules, PlannerSettings(method="ga2", seed=3))
    result_zero = plan(modules, PlannerSettings(method="ga2", seed=3, lambda3=0.0))
    assert result_default.best_fitness_history == result_zero.best_fitness_history
    assert np.array_equal(result_default.structure.cells, result_zero.structure.cells)


def test_exhaustive_bulk_form_carries_lambda3():
    rng = np.random.default_rng(5)
    modules = heterogeneous(5, rng)
    model = FitnessModel.from_modules(modules, lambda3=0.5)
    shape = np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, -1]])
    assignments = np.stack([rng.permutation(5) for _ in range(20)])
    mass_matrix = model.masses[assignments]
    bulk = shape_fitness(shape, mass_matrix, model).fitness
    cells = np.empty((20, 5, 2), dtype=np.int64)
    cells[np.arange(20)[:, None], assignments] = shape[None]
    assert bulk == pytest.approx(evaluate_cells(cells, model).fitness, rel=1e-12)


@pytest.mark.parametrize("method", ["default", "exhaustive", "ga2"])
def test_planned_fitness_includes_the_term(method):
    rng = np.random.default_rng(11)
    modules = heterogeneous(5, rng)
    settings = PlannerSettings(method=method, seed=2, lambda3=0.01, hover_constraint=False)
    result = plan(modules, settings)
    energy = plain_hover_energy(result.structure.positions, result.structure.total_mass)
    paper = structure_fitness(result.structure).fitness
    assert result.fitness == pytest.approx(paper - 0.01 * energy, rel=1e-12)
    if method == "exhaustive":  # the proven optimum of the weighted objective
        assert result.best_fitness_history[-1] == pytest.approx(result.fitness, rel=1e-9)


def test_negative_lambda3_is_refused_and_cli_exposes_it():
    with pytest.raises(SettingsError, match="lambda3"):
        PlannerSettings(lambda3=-1.0).validated()
    assert build_parser().parse_args(["case1", "--lambda3", "0.002"]).lambda3 == 0.002
    assert build_parser().parse_args(["case1"]).lambda3 == 0.0
