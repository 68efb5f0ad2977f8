"""Measurement noise statistics and reproducibility."""

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_common.geometry import quaternion_multiply
from modquad_sim.errors import SimSettingsError
from modquad_sim.sensors import MAX_STDS, measure, NoiseParams


def test_noise_has_the_configured_standard_deviations_and_keeps_the_quaternion_unit():
    noise = NoiseParams(position_std=0.01, velocity_std=0.03, attitude_std=0.02, rate_std=0.05)
    q = np.array([0.8, 0.2, -0.4, 0.4]) / np.linalg.norm([0.8, 0.2, -0.4, 0.4])
    truth = make_state((1, 2, 3), (0.1, 0.2, 0.3), q, (0.5, -0.5, 0.2))
    rng = np.random.default_rng(7)
    samples = np.array([measure(truth, noise, rng) for _ in range(6000)])
    np.testing.assert_allclose((samples[:, 0:3] - truth[0:3]).std(axis=0), 0.01, rtol=0.05)
    np.testing.assert_allclose((samples[:, 3:6] - truth[3:6]).std(axis=0), 0.03, rtol=0.05)
    np.testing.assert_allclose((samples[:, 10:13] - truth[10:13]).std(axis=0), 0.05, rtol=0.05)
    np.testing.assert_allclose(np.linalg.norm(samples[:, 6:10], axis=1), 1.0, atol=1e-14)
    # error rotation q^-1 q_meas: its rotation vector has the attitude std per axis
    conj = q * [1, -1, -1, -1]
    errors = np.array([quaternion_multiply(conj, s) for s in samples[:, 6:10]])
    rotvec = 2 * errors[:, 1:] * np.sign(errors[:, :1])
    np.testing.assert_allclose(rotvec.std(axis=0), 0.02, rtol=0.05)


def test_zero_noise_is_exact_and_seeds_reproduce():
    truth = make_state((1, 2, 3))
    np.testing.assert_array_equal(
        measure(truth, NoiseParams(0, 0, 0, 0), np.random.default_rng(0)), truth
    )
    a = measure(truth, NoiseParams(), np.random.default_rng(3))
    b = measure(truth, NoiseParams(), np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


def test_negative_std_is_rejected():
    with pytest.raises(SimSettingsError, match="rate_std"):
        NoiseParams(rate_std=-1.0)


def test_stds_are_bounded_by_their_plausible_maxima():
    # issue 16 item 7: attitude noise 1.0 rad brought a hover to the ground; at most 0.1 rad
    assert MAX_STDS["attitude_std"] == 0.1
    for name, largest in MAX_STDS.items():
        NoiseParams(**{name: largest})
        with pytest.raises(SimSettingsError, match=f"{name} must be finite and in \\[0, "):
            NoiseParams(**{name: largest * 1.001})


def test_the_node_parameters_have_the_core_ranges():
    pytest.importorskip("rclpy")
    from modquad_sim.simulator_node import PARAMETERS

    for name, largest in MAX_STDS.items():
        default, descriptor = PARAMETERS[name.replace("_std", "_noise_std")]
        (bounds,) = descriptor.floating_point_range
        assert (bounds.from_value, bounds.to_value) == (0.0, largest)
        assert not descriptor.read_only  # the world's noise may change in flight
        assert 0.0 <= default <= largest
