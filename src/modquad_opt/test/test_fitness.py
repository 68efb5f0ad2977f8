"""Fitness: the vectorised closed form against a plain per-structure SVD; hover allocation."""

import numpy as np
import pytest

from modquad_common.geometry import GRAVITY, skew
from modquad_common.inventory import load_inventory, Module
from modquad_common.structure import (
    FlightStructure,
    is_collinear,
    positions_from_cells,
    random_layout,
)
from modquad_opt.model.fitness import (
    evaluate_cells,
    evaluate_positions,
    FitnessModel,
    hover_margins_cells,
    hover_thrusts_cells,
    hover_thrusts_pinv,
    structure_fitness,
)


def heterogeneous(n, rng, isotropic=False):
    mods = []
    for k in range(n):
        j = rng.uniform(0.02, 0.3, 3)
        if isotropic:
            j[1] = j[0]
        mods.append(Module(f"m{k}", float(rng.uniform(1, 5.5)), tuple(j), 60.0))
    return tuple(mods)


def svd_fitness(positions, masses, inertias, lambda1, lambda2):
    """Independent reference: build J_S and D_bar element by element, take an SVD."""
    j_s = np.diag(inertias.sum(axis=0)).astype(float)
    for m, (x, y, _) in zip(masses, positions, strict=True):
        j_s += m * np.array([[y * y, -x * y, 0], [-x * y, x * x, 0], [0, 0, x * x + y * y]])
    d_hat = np.hstack([skew(d) for d in positions])
    sigma = np.linalg.svd(np.linalg.inv(j_s) @ d_hat, compute_uv=False)
    return (
        -lambda1 * sigma[0] / sigma[-1] - lambda2 * (1 / sigma[-1]) ** 2,
        sigma[0] / sigma[-1],
        sigma[-1],
    )


@pytest.mark.parametrize("n", [3, 4, 7, 12, 30, 37])
def test_vectorised_fitness_equals_svd(n):
    rng = np.random.default_rng(n)
    mods = heterogeneous(n, rng)
    model = FitnessModel.from_modules(mods, module_size=0.37, lambda1=0.7, lambda2=1.3)
    pop = np.stack([random_layout(n, rng)[rng.permutation(n)] for _ in range(200)])
    batch = evaluate_cells(pop, model)
    from_positions = evaluate_positions(
        positions_from_cells(pop, model.masses, model.module_size), model
    )
    finite = 0
    for k, cells in enumerate(pop):
        if is_collinear(cells):
            assert batch.fitness[k] == -np.inf and from_positions.fitness[k] == -np.inf
            continue
        finite += 1
        d = positions_from_cells(cells, model.masses, model.module_size)
        fit, cond, smin = svd_fitness(d, model.masses, model.inertias, 0.7, 1.3)
        for result in (batch, from_positions):
            assert result.fitness[k] == pytest.approx(fit, rel=1e-9)
            assert result.condition[k] == pytest.approx(cond, rel=1e-9)
            assert result.sigma_min[k] == pytest.approx(smin, rel=1e-9)
    assert finite >= 50  # most random layouts are not straight lines


def test_collinear_is_exactly_minus_inf_and_near_collinear_is_finite():
    rng = np.random.default_rng(1)
    mods = heterogeneous(6, rng)
    model = FitnessModel.from_modules(mods)
    line = np.array([[k, 0] for k in range(6)])
    column = np.array([[2, k] for k in range(6)])
    hook = line.copy()
    hook[-1] = [4, 1]
    batch = evaluate_cells(np.stack([line, column, hook]), model)
    assert batch.fitness[0] == -np.inf and batch.fitness[1] == -np.inf
    assert np.isinf(batch.condition[:2]).all() and (batch.sigma_min[:2] == 0).all()
    assert np.isfinite(batch.fitness[2])
    s = FlightStructure(mods, line, 0.4)
    assert structure_fitness(s).fitness == -np.inf


def test_translation_invariance_and_reflection_symmetry():
    rng = np.random.default_rng(2)
    mods = heterogeneous(9, rng)
    model = FitnessModel.from_modules(mods)
    cells = random_layout(9, rng)
    variants = np.stack([cells, cells + [7, -3], cells * [-1, 1], cells * [1, -1], -cells])
    f = evaluate_cells(variants, model).fitness
    np.testing.assert_allclose(f, f[0], rtol=1e-12)


def test_five_equal_plus_beats_other_examples():
    mods = load_inventory("five_equal")
    model = FitnessModel.from_modules(mods)
    plus = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
    tee = np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, 2]])
    ell = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]])
    f = evaluate_cells(np.stack([plus, tee, ell]), model).fitness
    assert f[0] > f[1] > f[2] > -np.inf


def test_hover_allocation_min_norm_balances_weight_and_torque():
    rng = np.random.default_rng(5)
    mods = heterogeneous(8, rng)
    model = FitnessModel.from_modules(mods)
    cells = random_layout(8, rng)
    s = FlightStructure(mods, cells, model.module_size)
    thrust = hover_thrusts_cells(cells, model)[0]
    np.testing.assert_allclose(thrust, hover_thrusts_pinv(s.positions, s.total_mass), rtol=1e-9)
    # upright forces: sum = M g, torque sum d x f z = 0
    f = np.zeros((8, 3))
    f[:, 2] = thrust
    assert f[:, 2].sum() == pytest.approx(s.total_mass * GRAVITY)
    np.testing.assert_allclose(np.cross(s.positions, f).sum(axis=0), 0.0, atol=1e-9)
    # not proportional to mass when masses differ, yet no more energy than the mass-proportional
    # one
    proportional = s.masses * GRAVITY
    assert not np.allclose(thrust, proportional)
    assert thrust @ thrust <= proportional @ proportional + 1e-9
    margin = hover_margins_cells(cells, model)[0]
    assert margin == pytest.approx(np.min(s.max_thrusts - thrust))
