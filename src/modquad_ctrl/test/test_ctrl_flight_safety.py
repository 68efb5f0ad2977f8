"""modquad_ctrl.flight_safety: the rules of the flight-locked controller parameters (issue 16
items 6-7), against closed forms of the gain models and the named constants.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from modquad_common.inventory import load_inventory
from modquad_common.module_model import MODULE_ANGLE_BANDWIDTH
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import ControlParams, Gains
from modquad_ctrl.flight_phases import FlightPhase
from modquad_ctrl.flight_safety import (
    BANDWIDTH_SEPARATION,
    FEEDFORWARD_MASS_FRACTION,
    FLIGHT_LOCKED,
    frequency_limit,
    locked_change,
    NOMINAL_MODEL_FACTOR,
    realised_frequencies,
    safety_violation,
    structure_moments,
)

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture(scope="module")
def plus() -> ControlParams:
    return ControlParams.from_structure(FlightStructure(load_inventory("five_equal"), PLUS, 0.4))


def _nominal(params: ControlParams, mass_factor: float = 1.0, inertia_factor: float = 1.0):
    moments = structure_moments(params)
    return {
        "nominal_mass": params.mass * mass_factor,
        "nominal_inertia": tuple(j * inertia_factor for j in moments),
    }


def test_the_limit_is_the_module_angle_bandwidth_over_the_separation():
    assert frequency_limit() == MODULE_ANGLE_BANDWIDTH / BANDWIDTH_SEPARATION
    assert frequency_limit(30.0) == pytest.approx(20.0)
    # the default gains fly below it
    assert Gains().attitude_frequency < frequency_limit()
    assert safety_violation(Gains(), None) is None


def test_moments_are_the_diagonal_of_the_structure_inertia(plus):
    np.testing.assert_allclose(structure_moments(plus), np.diag(plus.inertia))


def test_fixed_gains_realise_the_frequencies_of_the_closed_form(plus):
    # Kp = M_g wp^2 on a body of mass M: wp sqrt(M_g / M); K_R = J_g wa^2: wa sqrt(J_g / J)
    moments = structure_moments(plus)
    inertia = (moments[0] * 4.0, moments[1], moments[2] * 0.25)
    gains = Gains(gain_mode="fixed", nominal_mass=plus.mass * 2.0, nominal_inertia=inertia)
    position, attitude = realised_frequencies(gains, plus)
    assert position == pytest.approx(gains.position_frequency * math.sqrt(2.0))
    assert attitude == pytest.approx(gains.attitude_frequency * 2.0)  # the fastest axis
    # scaled gains (or no structure yet): the gains' own frequencies
    assert realised_frequencies(Gains(position_frequency=3.0), plus) == (3.0, 6.0)
    assert realised_frequencies(gains, None) == (2.0, 6.0)


@pytest.mark.parametrize("loop", ["position", "attitude"])
def test_a_loop_above_the_limit_is_refused_at_the_limit_accepted(plus, loop):
    name = f"{loop}_frequency"
    limit = frequency_limit()
    assert safety_violation(Gains(**{name: limit}), plus) is None
    reason = safety_violation(Gains(**{name: limit * 1.001}), plus)
    assert reason is not None and f"the {loop} loop would run at" in reason
    assert f"{MODULE_ANGLE_BANDWIDTH:g} rad/s / {BANDWIDTH_SEPARATION:g}" in reason
    # issue 16 item 7: attitude 100 and position 50 rad/s
    assert safety_violation(Gains(**{name: 100.0 if loop == "attitude" else 50.0}), None)
    # a slower module refuses what a faster one allows
    assert safety_violation(Gains(**{name: limit}), plus, MODULE_ANGLE_BANDWIDTH / 2)


def test_fixed_gains_realised_too_fast_on_a_light_structure_are_refused(plus):
    # within the model factor, but wa sqrt(2) = 8.5 rad/s on this structure: above the limit
    gains = Gains(gain_mode="fixed", **_nominal(plus, 1.0, NOMINAL_MODEL_FACTOR))
    reason = safety_violation(gains, plus)
    assert reason is not None and "attitude loop would run at 8.49 rad/s" in reason
    slower = Gains(
        gain_mode="fixed",
        attitude_frequency=frequency_limit() / math.sqrt(NOMINAL_MODEL_FACTOR),
        **_nominal(plus, 1.0, NOMINAL_MODEL_FACTOR),
    )
    assert safety_violation(slower, plus) is None


@pytest.mark.parametrize(
    "factor", [NOMINAL_MODEL_FACTOR * 1.01, 1 / (NOMINAL_MODEL_FACTOR * 1.01)]
)
def test_a_fixed_gain_model_outside_the_factor_is_refused(plus, factor):
    inside = Gains(gain_mode="fixed", **_nominal(plus, 1 / NOMINAL_MODEL_FACTOR))
    assert safety_violation(inside, plus) is None
    reason = safety_violation(Gains(gain_mode="fixed", **_nominal(plus, factor)), plus)
    assert reason is not None and "gain_mode fixed: nominal_mass" in reason
    assert f"not within a factor {NOMINAL_MODEL_FACTOR:g}" in reason
    moments = _nominal(plus, 1.0, factor)["nominal_inertia"]
    reason = safety_violation(
        Gains(
            gain_mode="fixed",
            attitude_frequency=1.0,
            nominal_mass=plus.mass,
            nominal_inertia=(moments[0], *structure_moments(plus)[1:]),
        ),
        plus,
    )
    assert reason is not None and "nominal_inertia[0]" in reason


def test_nominal_feedforward_holds_the_mass_within_the_payload_fraction(plus):
    inside = 1 - FEEDFORWARD_MASS_FRACTION * 0.99
    gains = Gains(feedforward_model="nominal", **_nominal(plus, inside))
    assert safety_violation(gains, plus) is None
    for factor in (1 - FEEDFORWARD_MASS_FRACTION * 1.01, 1 + FEEDFORWARD_MASS_FRACTION * 1.01):
        reason = safety_violation(
            Gains(feedforward_model="nominal", **_nominal(plus, factor)), plus
        )
        assert reason is not None and f"(at most {FEEDFORWARD_MASS_FRACTION:.0%})" in reason
    # issue 16 item 7: gain_mode fixed + feedforward_model nominal + nominal_mass 0.01
    item_7 = Gains(
        gain_mode="fixed",
        feedforward_model="nominal",
        nominal_mass=0.01,
        nominal_inertia=structure_moments(plus),
    )
    reason = safety_violation(item_7, plus)
    assert reason is not None and "nominal_mass 0.01 kg, 100% off" in reason
    # the nominal values do not matter while nothing uses them
    unused = Gains(nominal_mass=0.01, nominal_inertia=(1e5, 1e5, 1e5))
    assert safety_violation(unused, plus) is None


def test_item_6_huge_nominal_inertia_is_refused_once_it_is_used(plus):
    gains = Gains(gain_mode="fixed", nominal_mass=plus.mass, nominal_inertia=(1e308,) * 3)
    reason = safety_violation(gains, plus)
    assert reason is not None and "attitude loop would run at" in reason


@pytest.mark.parametrize("phase", [FlightPhase.TAKEOFF, FlightPhase.FLIGHT, FlightPhase.LANDING])
def test_flight_locked_parameters_are_refused_while_airborne(phase):
    for name in FLIGHT_LOCKED:
        reason = locked_change([name], phase)
        assert reason == (
            f"{name} is flight-locked: not changed while airborne (phase {phase.value}); "
            "land first"
        )
    reason = locked_change(["gain_mode", "nominal_mass", "future_stamp_tolerance"], phase)
    assert reason is not None and reason.startswith("gain_mode, nominal_mass are flight-locked")
    assert locked_change(["future_stamp_tolerance"], phase) is None
    assert locked_change([], phase) is None


@pytest.mark.parametrize("phase", [None, FlightPhase.ON_GROUND, FlightPhase.LANDED])
def test_every_parameter_changes_on_the_ground(phase):
    assert locked_change(FLIGHT_LOCKED, phase) is None
