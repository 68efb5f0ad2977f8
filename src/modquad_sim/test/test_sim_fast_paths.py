"""The simulator core's per-period fast paths equal, bit for bit, the formulations they replace.

Each fast path (issue 19: the simulator core's cost per control period) is compared with the
plain numpy formulation it replaced, written out here, on seeded random inputs, with exact
equality: a speed-up must leave seeded runs unchanged (``benchmarks/sim_digest.py`` checks
whole runs across checkouts).
"""

import math

import numpy as np
import pytest
from sim_structures import lopsided

from modquad_common.body_state import POSITION, QUATERNION, RATES, VELOCITY
from modquad_common.geometry import quaternion_multiply, wrap_angle
from modquad_sim.actuators import ActuatorParams, command_error
from modquad_sim.disturbances.gust import _GustProcess, gust_next, gust_start, GustParams
from modquad_sim.dynamics import extended_wrenches, from_extended, StructureBody, to_extended
from modquad_sim.sensors import measure, NoiseParams
from modquad_sim.simulation import _aligned_extended, SimParams

SEEDS = range(20)


def reference_measure(state, noise, rng):
    """sensors.measure before issue 19: numpy slices and quaternion_multiply."""
    truth = np.asarray(state, dtype=np.float64)
    draws = rng.standard_normal(12)
    out = truth.copy()
    out[POSITION] += noise.position_std * draws[0:3]
    out[VELOCITY] += noise.velocity_std * draws[3:6]
    out[RATES] += noise.rate_std * draws[9:12]
    delta = noise.attitude_std * draws[6:9]
    angle = float(np.linalg.norm(delta))
    if angle > 0.0:
        axis = delta / angle
        dq = np.concatenate([[math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis])
        out[QUATERNION] = quaternion_multiply(truth[QUATERNION], dq)
    return out


def random_state(rng):
    quaternion = rng.standard_normal(4)
    return np.concatenate(
        [
            rng.normal(0.0, 3.0, 3),
            rng.normal(0.0, 1.0, 3),
            quaternion / np.linalg.norm(quaternion),
            rng.normal(0.0, 0.5, 3),
        ]
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_measure_is_the_numpy_formulation_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    noise = NoiseParams(
        position_std=0.005, velocity_std=0.02, attitude_std=0.005 * (1 + seed), rate_std=0.01
    )
    for _ in range(50):
        state = random_state(rng)
        draw_seed = int(rng.integers(0, 2**32))  # the same draws for both formulations
        np.testing.assert_array_equal(
            measure(state, noise, np.random.default_rng(draw_seed)),
            reference_measure(state, noise, np.random.default_rng(draw_seed)),
        )
    # no attitude noise: the quaternion passes through untouched
    quiet = NoiseParams(position_std=0.0, velocity_std=0.0, attitude_std=0.0, rate_std=0.0)
    state = random_state(rng)
    np.testing.assert_array_equal(measure(state, quiet, np.random.default_rng(1)), state)


def reference_wrenches(stages, body):
    """dynamics.extended_wrenches before issue 19: one multiply per force row."""
    k, _, n = stages.shape
    sines = np.sin(stages[:, :4])
    thrust = stages[:, 4]
    forces = np.empty((k, 3, n))
    np.multiply(sines[:, 1], thrust, out=forces[:, 0])
    cos_b_thrust = np.multiply(sines[:, 3], thrust, out=forces[:, 2])
    np.multiply(sines[:, 0], cos_b_thrust, out=forces[:, 1])
    np.multiply(sines[:, 2], cos_b_thrust, out=forces[:, 2])
    return (forces.reshape(k, 3 * n) @ body.signed_wrench_map).tolist()


def random_actuators(rng, n):
    return np.column_stack(
        [rng.uniform(-4.0, 4.0, n), rng.uniform(-4.0, 4.0, n), rng.uniform(0.0, 5.0, n)]
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_extended_wrenches_are_the_row_by_row_products_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    params = SimParams(StructureBody.from_structure(lopsided()))
    n = params.body.positions.shape[0]
    stages = np.stack([to_extended(random_actuators(rng, n)) for _ in range(1 + seed % 7)])
    assert extended_wrenches(stages, params.body) == reference_wrenches(stages, params.body)


@pytest.mark.parametrize("seed", SEEDS)
def test_aligned_extended_is_align_angles_through_the_transposes_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    n = 5
    extended = to_extended(random_actuators(rng, n))
    command = random_actuators(rng, n)
    slow = to_extended(command - command_error(from_extended(extended), command))
    np.testing.assert_array_equal(_aligned_extended(extended, command), slow)
    # the state's angles, moved by whole turns to within half a turn of the command
    aligned = from_extended(_aligned_extended(extended, command))
    state = from_extended(extended)
    np.testing.assert_allclose(wrap_angle(aligned[:, :2] - state[:, :2]), 0.0, atol=1e-12)
    assert np.all(np.abs(aligned[:, :2] - command[:, :2]) <= math.pi + 1e-12)
    np.testing.assert_allclose(aligned[:, 2], state[:, 2], rtol=1e-12, atol=1e-12)  # C - (C - u)


@pytest.mark.parametrize("rate_limited", [False, True])
def test_stage_times_are_computed_as_before_and_cached(rate_limited):
    actuators = ActuatorParams(thrust_rate_limit=80.0) if rate_limited else ActuatorParams()
    params = SimParams(StructureBody.from_structure(lopsided()), actuators=actuators)
    for steps in (1, 3, 10, 64):
        times, decay = params.stage_times(steps)
        expected = params.dt * (np.arange(steps)[:, None] + np.array([0.5, 1.0])).ravel()
        np.testing.assert_array_equal(times, expected)
        if rate_limited:
            assert decay is None
        else:
            np.testing.assert_array_equal(
                decay, np.exp(-expected[:, None, None] / params.extended_time_constants)
            )
            assert not decay.flags.writeable
        assert params.stage_times(steps)[0] is times  # the same arrays, not recomputed
        assert not times.flags.writeable


def test_gust_process_draws_what_gust_next_draws():
    gust = GustParams(force_std=(1.0, 0.5, 0.3), torque_std=(0.05, 0.05, 0.02))
    process = _GustProcess(gust, 0, np.random.default_rng(9))
    reference_rng = np.random.default_rng(9)
    sample = gust_start(gust, reference_rng)
    np.testing.assert_array_equal(process.wrench, sample)
    body = object()
    for k in range(1, 40):
        assert process.apply_due(k * gust.period_ns, body) is body
        sample = gust_next(sample, gust, reference_rng)
        np.testing.assert_array_equal(process.wrench, sample)
