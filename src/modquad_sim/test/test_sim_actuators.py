"""Module actuator lags, wrapping, rate limits and saturation."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from sim_structures import square

from modquad_common.body_state import make_state
from modquad_common.geometry import wrap_angle
from modquad_sim.actuators import ActuatorParams, lag_response, saturate_command
from modquad_sim.dynamics import StructureBody
from modquad_sim.errors import SimSettingsError
from modquad_sim.simulation import SimParams, SimState, step


def params_with(dt, **actuator_settings):
    return SimParams(
        StructureBody.from_structure(square()),
        dt=dt,
        actuators=ActuatorParams(**actuator_settings),
    )


def test_thrust_and_angle_lags_reach_63_percent_at_one_time_constant():
    tau_t, tau_a = 0.04, 0.1
    params = params_with(tau_t / 40, thrust_time_constant=tau_t, angle_time_constant=tau_a)
    command = np.array([[0.2, -0.3, 30.0]] * 4)
    state = SimState(make_state((0, 0, 50.0)), np.zeros((4, 3)))
    at_tau_t = step(state, command, params, steps=40)
    assert at_tau_t.actuators[0, 2] == pytest.approx(30.0 * (1 - math.exp(-1)), rel=1e-12)
    assert at_tau_t.actuators[0, 2] / 30.0 == pytest.approx(0.632, abs=1e-3)
    at_tau_a = step(state, command, params, steps=100)
    np.testing.assert_allclose(
        at_tau_a.actuators[:, :2], np.array([[0.2, -0.3]] * 4) * (1 - math.exp(-1)), rtol=1e-12
    )


def test_angle_lag_turns_the_short_way_round():
    params = params_with(1e-3, angle_time_constant=0.1)
    command = np.array([[-3.0, 0.0, 0.0]] * 4)
    state = SimState(make_state((0, 0, 50.0)), np.array([[3.0, 0.0, 0.0]] * 4))
    short_error = 2 * math.pi - 6.0  # from +3 across +pi to -3
    after = step(state, command, params, steps=100)
    expected = wrap_angle(3.0 + short_error * (1 - math.exp(-1)))
    np.testing.assert_allclose(after.actuators[:, 0], expected, atol=1e-12)
    assert np.all(np.abs(after.actuators[:, 0]) > 3.0)  # went through pi, never through 0
    settled = step(state, command, params, steps=3000)
    np.testing.assert_allclose(settled.actuators[:, 0], -3.0, atol=1e-9)


def test_rate_limited_lag_matches_numerical_integration():
    settings = ActuatorParams(
        thrust_time_constant=0.04,
        angle_time_constant=0.1,
        thrust_rate_limit=100.0,
        angle_rate_limit=2.0,
    )
    start = np.array([[0.0, 0.5, 0.0], [0.1, 0.0, 50.0]])
    command = np.array([[1.0, 0.45, 50.0], [-0.2, 0.0, 10.0]])
    times = np.linspace(0.0, 1.0, 41)
    closed = lag_response(start, command, times, settings)
    tau = settings.time_constants
    limit = settings.rate_limits

    def rhs(_, u):
        return np.clip(
            (command.ravel() - u) / np.tile(tau, 2), -np.tile(limit, 2), np.tile(limit, 2)
        )

    numeric = solve_ivp(
        rhs, (0, 1), start.ravel(), t_eval=times, rtol=1e-10, atol=1e-10, max_step=1e-3
    ).y.T
    np.testing.assert_allclose(closed.reshape(len(times), -1), numeric, atol=1e-6)
    # the limited phase is linear: thrust 0 -> 50 at 100 N/s is 20 N at 0.2 s
    assert closed[8, 0, 2] == pytest.approx(20.0, abs=1e-12)


def test_thrust_saturates_to_zero_and_max_thrust():
    structure = square()
    params = SimParams(StructureBody.from_structure(structure))
    command = np.array([[0.0, 0.0, 2 * 60.0], [0.0, 0.0, -5.0], [0.0, 0.0, 1e6], [0.0, 0.0, 30.0]])
    np.testing.assert_allclose(
        saturate_command(command, structure.max_thrusts)[:, 2], [60.0, 0.0, 60.0, 30.0]
    )
    state = SimState(make_state((0, 0, 1.0)), np.zeros((4, 3)))
    peak = np.zeros(4)
    for _ in range(40):
        state = step(state, command, params, steps=25)
        peak = np.maximum(peak, state.actuators[:, 2])
    assert np.all(peak <= structure.max_thrusts)
    np.testing.assert_allclose(state.actuators[:, 2], [60.0, 0.0, 60.0, 30.0], atol=1e-8)


@pytest.mark.parametrize(
    "settings, match",
    [
        ({"thrust_time_constant": 0.0}, "thrust_time_constant"),
        ({"angle_time_constant": float("nan")}, "angle_time_constant"),
        ({"thrust_rate_limit": -1.0}, "thrust_rate_limit"),
    ],
)
def test_bad_actuator_settings_are_named(settings, match):
    with pytest.raises(SimSettingsError, match=match):
        ActuatorParams(**settings)


def test_batched_steps_with_rate_limits_follow_the_closed_form():
    settings = ActuatorParams(thrust_rate_limit=80.0, angle_rate_limit=1.5)
    params = SimParams(StructureBody.from_structure(square()), dt=1e-3, actuators=settings)
    command = np.array([[0.8, -0.4, 45.0], [-3.0, 0.2, 10.0], [0.0, 0.0, 0.0], [0.3, 0.3, 60.0]])
    start = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 30.0], [0.1, -0.1, 20.0], [0.0, 0.0, 60.0]])
    state = SimState(make_state((0, 0, 50.0)), start)
    after = step(state, command, params, steps=300)
    expected = lag_response(
        start, saturate_command(command, params.body.max_thrusts), np.array([0.3]), settings
    )[0]
    np.testing.assert_allclose(after.actuators, expected, atol=1e-9)
    assert after.actuators[0, 2] == pytest.approx(
        0.3 * 80.0, abs=1e-9
    )  # still in the linear phase
