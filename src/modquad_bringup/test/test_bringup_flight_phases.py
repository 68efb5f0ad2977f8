"""Closed loop (ROS-free runner) of issue 15: flight phases, landing, safe actions split by
physics, the reference governor in flight, the default integral action.

The must-show figures are printed by ``benchmarks/bench_fault_flights.py`` (all seeds, longer
flights); these flights are each just long enough to show their point.
"""

import dataclasses
import math

import numpy as np
import pytest

from modquad_bringup.evaluation.study import AGGRESSIVE
from modquad_bringup.runner import NO_NOISE, run, RunConfig
from modquad_common.geometry import GRAVITY
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.flight_phases import MAX_DESCENT_SPEED, MAX_TOUCHDOWN_SPEED
from modquad_ctrl.trajectories import Hover
from modquad_sim.disturbances import Disturbances, Payload
from modquad_sim.faults import ModuleFault
from modquad_sim.metrics import quaternion_angle

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
T_CELLS = np.array([[0, 0], [1, 0], [2, 0], [1, 1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def case1_block(scale: float = 1.0) -> FlightStructure:
    modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * scale) for m in load_inventory("case1")
    )
    return FlightStructure(modules, np.array([[i % 6, i // 6] for i in range(30)]), 0.4)


def _phase_spans(result) -> list[str]:
    """The phases in the order they were entered."""
    spans: list[str] = []
    for phase in result.phases:
        if not spans or spans[-1] != phase:
            spans.append(phase)
    return spans


def test_take_off_flight_landing_landed(plus):
    result = run(
        plus,
        Hover((0.0, 0.0, 1.5)),
        RunConfig(duration=14.0, start="ground", land_at=6.0),
        np.random.default_rng(0),
    )
    assert _phase_spans(result) == ["takeoff", "flight", "landing", "landed"]
    assert result.lift_off_time is not None and result.lift_off_time < 1.0
    phases = np.array(result.phases)
    landing = phases == "landing"
    assert -result.states[landing, 5].min() <= MAX_DESCENT_SPEED  # descends at <= 0.5 m/s
    assert result.touchdown_speed is not None
    assert result.touchdown_speed <= MAX_TOUCHDOWN_SPEED  # touches down at <= 0.3 m/s
    landed = phases == "landed"
    np.testing.assert_array_equal(result.commands[landed, :, 2], 0.0)  # idle on the ground
    np.testing.assert_allclose(result.states[landed, 2], 0.0, atol=1e-6)
    assert result.over_limit_samples == 0


def test_take_off_holds_the_attitude_level_and_the_feed_forward_off_on_the_ground():
    """The d2 deadlock of issue 15: with the limits lowered and the aggressive attitude
    reference, the structure used to sit on the ground spending its thrust on torque. On the
    ground the reference is level without feed-forward: it lifts off at once and no command is
    above a limit.
    """
    structure = case1_block(0.7)
    result = run(
        structure,
        AGGRESSIVE,
        RunConfig(duration=6.0, start="ground"),
        np.random.default_rng(0),
    )
    assert result.lift_off_time is not None and result.lift_off_time < 1.0
    assert int(np.count_nonzero(result.over_limit)) == 0
    before = result.times < result.lift_off_time
    np.testing.assert_array_equal(result.reference_scales[before], 0.0)
    assert _phase_spans(result)[:2] == ["takeoff", "flight"]


def test_governor_slows_the_reference_rather_than_saturate():
    """Max thrusts x 0.65 on the aggressive reference (the block hovers at 85 % of them): the
    peaks of the angular acceleration are out of reach. Without the governor the allocation
    cuts torque or lateral force there; with it the feed-forward is scaled (sigma < 1) so that
    every allocation is exact, with the attitude tracked as well.
    """
    structure = case1_block(0.65)
    config = RunConfig(duration=8.0, noise=NO_NOISE)
    governed = run(structure, AGGRESSIVE, config, np.random.default_rng(0))
    ungoverned = dataclasses.replace(config, governor=False)
    bare = run(structure, AGGRESSIVE, ungoverned, np.random.default_rng(0))
    assert set(bare.statuses) > {"ok"}  # the allocation had to cut
    assert set(governed.statuses) == {"ok"}  # the governor kept every demand reachable
    assert governed.governor_scales.min() < 1.0
    assert int(np.count_nonzero(governed.over_limit)) == 0
    assert governed.tracking.attitude_rms < 1.1 * bare.tracking.attitude_rms


def test_collinear_with_the_mass_centre_on_the_line_descends_level_and_lands(plus):
    """The plus loses both arms along y: the three modules left are on the x axis through the
    mass centre (c = 0), so a level hover exists: the safe action is a level descent and a
    landing at <= 0.3 m/s (issue 15), not a thrust cut.
    """
    faults = (ModuleFault("m3", 1.0, "dead"), ModuleFault("m5", 1.0, "dead"))
    result = run(
        plus,
        Hover((0.0, 0.0, 2.0)),
        RunConfig(duration=14.0, noise=NO_NOISE, faults=faults),
        np.random.default_rng(0),
    )
    after = (result.times >= 1.0 - 1e-9) & (np.array(result.phases) != "landed")
    assert set(np.array(result.statuses)[after]) == {"under_actuated"}
    assert set(np.array(result.safe_actions)[after]) == {"level descent"}
    assert _phase_spans(result) == ["flight", "landing", "landed"]
    attitude = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    assert np.degrees(attitude.max()) < 1.0  # level all the way down
    assert result.touchdown_speed is not None
    assert result.touchdown_speed <= MAX_TOUCHDOWN_SPEED
    assert result.over_limit_samples == 0


@pytest.mark.parametrize("height", [0.5, 2.0])
def test_collinear_with_the_mass_centre_off_the_line_cuts_thrust_and_falls(height):
    """A T losing its stem: its dead mass is off the line of the three left (c != 0): no level
    equilibrium exists, the safe action is the thrust cut, and the structure falls at about the
    free-fall speed sqrt(2 g h) (less the thrust decay and the last sample's gap).
    """
    structure = FlightStructure(load_inventory("five_equal")[:4], T_CELLS, 0.4)
    fault = ModuleFault(structure.modules[3].id, 1.0, "dead")
    result = run(
        structure,
        Hover((0.0, 0.0, height)),
        RunConfig(duration=3.0, noise=NO_NOISE, faults=(fault,)),
        np.random.default_rng(0),
    )
    after = result.times >= 1.0 - 1e-9
    falling = after & (np.array(result.phases) != "landed")  # then idle on the ground
    assert set(np.array(result.safe_actions)[falling]) == {"thrust cut"}
    np.testing.assert_array_equal(result.commands[after, :, 2], 0.0)
    free_fall = math.sqrt(2.0 * GRAVITY * height)
    assert result.touchdown_speed is not None
    assert 0.7 * free_fall < result.touchdown_speed <= free_fall


@pytest.mark.slow
@pytest.mark.parametrize(
    "disturbances",
    [
        Disturbances(wind_force=(20.0, 0.0, 0.0)),
        Disturbances(payload=Payload(10.0, (0.0, 0.0, 0.0), 5.0)),
    ],
    ids=["wind 20 N", "payload 10 kg"],
)
def test_default_integral_action_rejects_wind_and_payload(disturbances):
    """Issue 15's residual with the shipped defaults, one noise seed (all five: the benchmark):
    the mean position error over the last 5 s of a 30 s hover of case1 from the ground is below
    5 mm (PD leaves 49.6 mm for the wind and 243 mm for the payload).
    """
    structure = case1_block()
    result = run(
        structure,
        Hover((0.0, 0.0, 1.0)),
        RunConfig(duration=30.0, start="ground", disturbances=disturbances),
        np.random.default_rng(0),
    )
    window = result.times >= 25.0 - 1e-9
    error = result.states[window, 0:3] - result.reference_positions[window]
    assert np.linalg.norm(error.mean(axis=0)) < 5e-3
