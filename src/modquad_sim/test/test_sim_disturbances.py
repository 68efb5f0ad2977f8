"""External disturbances in the simulator core: wind force and torque, the gust process, the
payload mass step, validation and determinism.
"""

import math

import numpy as np
import pytest
from sim_structures import lopsided, square

from modquad_sim.disturbances import Disturbances, gust_series, GustParams, Payload
from modquad_sim.errors import SimSettingsError
from modquad_sim.simulation import hover_command, SimConfig, Simulator

MS = 1_000_000


def drifting(structure=None, seed=0, **settings):
    """A simulator in weightless space (gravity 0, thrust 0), at rest 100 m up."""
    settings.setdefault("initial_position", (1.0, -2.0, 100.0))
    config = SimConfig(gravity=0.0, command_timeout=None, **settings)
    return Simulator(structure or square(), config, np.random.default_rng(seed))


def test_a_constant_external_force_accelerates_the_body_at_f_over_m_in_the_world_frame():
    force = (3.0, -1.5, 2.0)
    # a yawed start: the wind is in the world frame whatever the attitude
    sim = drifting(lopsided(), disturbances=Disturbances(wind_force=force), initial_yaw=0.7)
    mass = sim.mass
    sim.advance(2000 * MS)
    t, accel = 2.0, np.array(force) / mass
    body = sim.state.body
    np.testing.assert_allclose(body[3:6], accel * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        body[0:3], np.array([1.0, -2.0, 100.0]) + 0.5 * accel * t * t, rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(
        body[10:13], 0.0, atol=1e-15
    )  # through the mass centre: no rotation


def test_the_force_adds_to_gravity_and_the_modules_hover_thrust():
    structure = square()
    sim = Simulator(
        structure,
        SimConfig(
            initial_position=(0, 0, 50),
            command_timeout=None,
            disturbances=Disturbances(wind_force=(0, 0, -8.0)),
        ),
        np.random.default_rng(0),
    )
    sim.set_command(hover_command(structure), 0)
    sim.advance(1000 * MS)  # thrust settled on m g per module
    v0 = sim.state.body[5]
    sim.advance(500 * MS)
    assert sim.state.body[5] - v0 == pytest.approx(-8.0 / structure.total_mass * 0.5, rel=1e-6)


def test_a_constant_torque_about_a_principal_axis_spins_the_body_at_tau_over_j():
    structure = square()  # symmetric: J_S diagonal, z a principal axis
    sim = drifting(structure, disturbances=Disturbances(wind_torque=(0.0, 0.0, 0.4)))
    j_zz = structure.inertia[2, 2]
    assert np.allclose(structure.inertia, np.diag(np.diag(structure.inertia)))
    sim.advance(1500 * MS)
    rates = sim.state.body[10:13]
    np.testing.assert_allclose(rates, [0.0, 0.0, 0.4 / j_zz * 1.5], rtol=1e-12, atol=1e-15)
    yaw = 0.5 * 0.4 / j_zz * 1.5**2
    q = sim.state.body[6:10]
    np.testing.assert_allclose(q, [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], atol=1e-9)


def test_the_payload_step_changes_mass_and_inertia_as_computed_by_hand():
    structure = square()  # 4 x 2 kg at (+-0.2, +-0.2) m, module inertia (0.07, 0.07, 0.033)
    # by hand: J_xx = J_yy = 4 (0.07 + 2 * 0.2^2) = 0.6, J_zz = 4 (0.033 + 2 * 0.08) = 0.772
    np.testing.assert_allclose(structure.inertia, np.diag([0.6, 0.6, 0.772]), atol=1e-12)
    payload = Payload(mass=1.5, inertia=(0.01, 0.02, 0.03), time=0.25)
    sim = drifting(structure, disturbances=Disturbances(payload=payload))
    sim.advance(240 * MS)
    assert sim.mass == 8.0
    sim.advance(20 * MS)
    assert sim.mass == 9.5
    np.testing.assert_allclose(sim.inertia, np.diag([0.61, 0.62, 0.802]), atol=1e-12)
    sim.reset()  # a new flight: no payload until it comes due again
    assert sim.mass == 8.0


def test_a_payload_makes_the_hover_thrust_of_the_bare_structure_sink_at_the_expected_rate():
    structure = square()
    payload = Payload(mass=2.0, time=1.0)
    sim = Simulator(
        structure,
        SimConfig(
            initial_position=(0, 0, 50),
            command_timeout=None,
            disturbances=Disturbances(payload=payload),
        ),
        np.random.default_rng(0),
    )
    sim.set_command(hover_command(structure), 0)
    sim.advance(1000 * MS)
    v0 = sim.state.body[5]
    sim.advance(500 * MS)
    # thrust M g on a mass M + m_p: a = g (M / (M + m_p) - 1) = -g m_p / (M + m_p)
    expected = -9.81 * 2.0 / 10.0 * 0.5
    assert sim.state.body[5] - v0 == pytest.approx(expected, rel=1e-6)


def test_the_gust_process_has_the_stated_mean_variance_and_correlation():
    gust = GustParams(
        force_std=(2.0, 1.0, 0.5),
        torque_std=(0.3, 0.0, 0.1),
        time_constant=0.5,
        sample_period=0.05,
    )
    samples = gust_series(gust, 40_000, np.random.default_rng(12345))
    phi = math.exp(-0.1)
    assert gust.correlation == pytest.approx(phi)
    stds = gust.stds
    active = stds > 0
    np.testing.assert_array_equal(samples[:, ~active], 0.0)
    x = samples[:, active] / stds[active]  # unit-variance components
    # effective sample count of an AR(1) mean: N (1 - phi) / (1 + phi) ~ 1900 -> std of the mean
    # ~ 0.023; 5 of those
    assert np.all(np.abs(x.mean(axis=0)) < 0.12)
    # the variance estimate's relative std ~ sqrt(2 (1 + phi^2) / ((1 - phi^2) N)) ~ 0.03
    np.testing.assert_allclose(x.var(axis=0), 1.0, atol=0.15)
    for lag in (1, 10):  # 10 sample periods = tau_g: correlation exp(-1)
        corr = (x[lag:] * x[:-lag]).mean(axis=0) / x.var(axis=0)
        np.testing.assert_allclose(corr, phi**lag, atol=0.05)
    # and the components are independent of each other
    cross = np.corrcoef(x.T)[np.triu_indices(x.shape[1], 1)]
    assert np.all(np.abs(cross) < 0.1)


def test_the_simulator_holds_each_gust_sample_for_one_period_from_its_own_generator():
    gust = GustParams(
        force_std=(1.0, 2.0, 0.5),
        torque_std=(0.05, 0.05, 0.0),
        time_constant=1.0,
        sample_period=0.01,
    )
    sim = drifting(disturbances=Disturbances(wind_force=(0.5, 0.0, 0.0), gust=gust), seed=7)
    expected = gust_series(gust, 30, np.random.default_rng(7).spawn(1)[0])
    seen = []
    for _ in range(30):
        seen.append(sim.external_wrench - np.array([0.5, 0, 0, 0, 0, 0]))
        sim.advance(5 * MS)
        np.testing.assert_array_equal(
            sim.external_wrench - np.array([0.5, 0, 0, 0, 0, 0]), seen[-1]
        )
        sim.advance(5 * MS)
    np.testing.assert_allclose(np.array(seen), expected, rtol=0, atol=1e-15)


def test_gusts_are_deterministic_for_a_seed_and_leave_the_noise_stream_alone():
    gust = GustParams(force_std=(1.0, 1.0, 1.0), torque_std=(0.1, 0.1, 0.1), sample_period=0.002)

    def run(seed, gusty):
        structure = lopsided()
        disturbances = Disturbances(gust=gust) if gusty else Disturbances()
        sim = Simulator(
            structure,
            SimConfig(initial_position=(0, 0, 20), disturbances=disturbances),
            np.random.default_rng(seed),
        )
        for _ in range(50):
            sim.set_command(hover_command(structure), sim.time_ns)
            sim.advance(10 * MS)
            sim.measure()
        # the noise Generator's position after 50 measurements
        return sim.state.body, sim.rng.bit_generator.state["state"]

    body_a, noise_a = run(3, True)
    body_b, noise_b = run(3, True)
    body_c, _ = run(4, True)
    body_calm, noise_calm = run(3, False)
    np.testing.assert_array_equal(body_a, body_b)
    assert not np.array_equal(body_a, body_c) and not np.array_equal(body_a, body_calm)
    assert noise_a == noise_b == noise_calm


def test_no_disturbance_is_bit_identical_to_a_calm_simulator():
    structure = lopsided()
    runs = []
    for disturbances in (Disturbances(), Disturbances(wind_force=(0.0, 0.0, 0.0))):
        sim = Simulator(
            structure,
            SimConfig(initial_position=(0, 0, 3), disturbances=disturbances),
            np.random.default_rng(1),
        )
        for k in range(20):
            command = hover_command(structure)
            command[:, 0] = 0.05 * math.sin(k)
            sim.set_command(command, sim.time_ns)
            sim.advance(10 * MS)
        runs.append(sim.state.body)
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize(
    ("build", "reason"),
    [
        (lambda: Disturbances(wind_force=(1.0, 2.0)), "wind_force must be 3 finite numbers"),
        (lambda: Disturbances(wind_torque=(0.0, math.nan, 0.0)), "wind_torque must be 3 finite"),
        (lambda: Disturbances(wind_force="abc"), "wind_force must be 3 numbers"),
        (lambda: GustParams(force_std=(1.0, -1.0, 0.0)), "force_std must be >= 0"),
        (lambda: GustParams(torque_std=(math.inf, 0.0, 0.0)), "torque_std must be 3 finite"),
        (lambda: GustParams(time_constant=0.0), "time_constant must be a finite time > 0"),
        (lambda: GustParams(sample_period=math.nan), "sample_period must be a finite time > 0"),
        (lambda: Payload(mass=0.0), "payload mass must be finite and > 0"),
        (lambda: Payload(mass=1.0, inertia=(0.1, -0.1, 0.0)), "payload inertia must be >= 0"),
        (lambda: Payload(mass=1.0, time=-2.0), "payload time must be a finite time >= 0"),
        (
            lambda: SimConfig(
                disturbances=Disturbances(
                    gust=GustParams(force_std=(1, 0, 0), sample_period=0.0015)
                )
            ),
            "multiple of the physics step",
        ),
        (lambda: SimConfig(disturbances="windy"), "disturbances must be a Disturbances"),
    ],
)
def test_bad_disturbance_settings_are_rejected_with_the_reason(build, reason):
    with pytest.raises(SimSettingsError, match=reason):
        build()
