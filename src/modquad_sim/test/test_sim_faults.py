"""Module faults in the simulator core: dead, weak, stuck, their timing, health and validation."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sim_structures import lopsided, square

from modquad_common.health import Health
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_sim.dynamics import derivative
from modquad_sim.faults import (
    available_max_thrusts,
    FaultError,
    MAX_FAULT_TIME,
    ModuleFault,
    parse_fault,
    parse_faults,
)
from modquad_sim.simulation import hover_command, SimConfig, Simulator

MS = 1_000_000
G = 9.81


def flying(structure=None, faults=(), **settings):
    """A simulator at 10 m holding its hover command (no timeout), actuators settled."""
    structure = structure or square()
    settings.setdefault("initial_position", (0.0, 0.0, 10.0))
    sim = Simulator(
        structure,
        SimConfig(command_timeout=None, faults=tuple(faults), **settings),
        np.random.default_rng(0),
    )
    sim.set_command(hover_command(structure), 0)
    sim.advance(1000 * MS)  # 25 thrust time constants: the actuators sit on the command
    return sim


def test_all_modules_dead_is_a_free_fall_of_the_whole_mass():
    sim = flying()
    mass = sim.mass
    for module in sim.structure.modules:
        sim.inject_fault(ModuleFault(module.id, sim.flight_time, "dead"))
    z0, vz0 = sim.state.body[2], sim.state.body[5]
    sim.advance(300 * MS)
    np.testing.assert_array_equal(sim.module_forces(), 0.0)
    t = 0.3
    # the hover left (numerically) zero velocity; RK4 integrates constant gravity exactly
    assert sim.state.body[5] == pytest.approx(vz0 - G * t, abs=1e-9)
    assert sim.state.body[2] == pytest.approx(z0 + vz0 * t - 0.5 * G * t * t, abs=1e-9)
    assert sim.mass == mass
    assert list(sim.health) == [Health.DEAD] * 4
    np.testing.assert_array_equal(sim.available_max_thrusts, 0.0)


def test_a_dead_module_gives_no_force_but_its_weight_still_pulls():
    structure = lopsided()
    sim = flying(structure)
    sim.inject_fault(ModuleFault("m4", sim.flight_time, "dead"))  # the heaviest module, 5.1 kg
    forces = sim.module_forces()
    np.testing.assert_array_equal(forces[3], 0.0)
    masses = structure.masses
    np.testing.assert_allclose(
        forces[:, 2], np.where(np.arange(5) == 3, 0.0, masses * G), rtol=1e-6
    )
    # vertical acceleration right after the fault: the others carry their own weight only, so
    # the dead module's weight pulls the whole mass down: a_z = -g m_4 / M
    wrench = np.concatenate(
        [forces.sum(axis=0), np.cross(structure.positions, forces).sum(axis=0)]
    )
    rates = derivative(sim.state.body, wrench, sim.params.constants)
    assert rates[5] == pytest.approx(-G * masses[3] / structure.total_mass, rel=1e-5)
    assert sim.mass == pytest.approx(structure.total_mass)
    assert sim.health[3] == Health.DEAD and sim.available_max_thrusts[3] == 0.0
    sim.set_command(np.tile([0.2, -0.1, 40.0], (5, 1)), sim.time_ns)
    sim.advance(200 * MS)
    np.testing.assert_array_equal(sim.module_forces()[3], 0.0)  # commands cannot revive it


def test_a_weak_module_is_capped_at_factor_times_max_thrust():
    sim = flying()
    max_thrust = sim.structure.max_thrusts[1]
    sim.inject_fault(ModuleFault("m2", sim.flight_time, "weak", 0.25))  # cap 15 N < hover 19.6 N
    cap = 0.25 * max_thrust
    assert sim.actuators[1, 2] == pytest.approx(
        cap
    )  # the thrust above the cap drops to it at once
    sim.set_command(np.tile([0.0, 0.0, max_thrust], (4, 1)), sim.time_ns)
    thrusts = []
    for _ in range(50):
        sim.advance(10 * MS)
        thrusts.append(sim.actuators[:, 2])
    thrusts = np.array(thrusts)
    assert thrusts[:, 1].max() <= cap
    assert thrusts[-1, 1] == pytest.approx(cap)
    assert thrusts[-1, 0] == pytest.approx(max_thrust, rel=1e-4)  # the healthy ones reach max
    assert sim.command[1, 2] == cap
    np.testing.assert_allclose(sim.available_max_thrusts, [60.0, cap, 60.0, 60.0])
    assert list(sim.health) == [Health.HEALTHY, Health.WEAK, Health.HEALTHY, Health.HEALTHY]


def test_a_stuck_module_holds_its_actuator_state_and_keeps_pushing():
    sim = flying()
    sim.set_command(np.tile([0.3, -0.2, 25.0], (4, 1)), sim.time_ns)
    sim.advance(37 * MS)  # mid-transient: a state no command asked for
    frozen = sim.actuators[2].copy()
    force = sim.module_forces()[2].copy()
    sim.inject_fault(ModuleFault("m3", sim.flight_time, "stuck"))
    sim.set_command(np.tile([-0.5, 0.4, 5.0], (4, 1)), sim.time_ns)
    sim.advance(1000 * MS)
    np.testing.assert_allclose(sim.actuators[2], frozen, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.module_forces()[2], force, rtol=0, atol=1e-12)
    assert np.linalg.norm(force) > 10.0
    np.testing.assert_allclose(sim.actuators[0], [-0.5, 0.4, 5.0], atol=1e-3)  # the others follow
    assert sim.health[2] == Health.STUCK
    assert sim.available_max_thrusts[2] == pytest.approx(frozen[2])


def test_a_stuck_module_keeps_pushing_when_the_command_times_out():
    structure = square()
    sim = Simulator(
        structure,
        SimConfig(initial_position=(0, 0, 10), command_timeout=0.1),
        np.random.default_rng(0),
    )
    sim.set_command(hover_command(structure), 0)
    sim.advance(100 * MS)
    frozen = sim.actuators[0].copy()
    sim.inject_fault(ModuleFault("m1", sim.flight_time, "stuck"))
    sim.advance(500 * MS)
    assert sim.command_timed_out()
    np.testing.assert_allclose(sim.actuators[0], frozen, atol=1e-12)
    assert sim.actuators[1, 2] < 1e-3 * frozen[2]


def test_scripted_faults_strike_at_the_first_step_at_or_after_their_time_and_once():
    faults = (ModuleFault("m1", 0.0105, "dead"), ModuleFault("m2", 0.02, "weak", 0.5))
    structure = square()
    sim = Simulator(
        structure, SimConfig(command_timeout=None, faults=faults), np.random.default_rng(0)
    )
    sim.set_command(hover_command(structure), 0)
    assert sim.pending_faults == faults
    sim.advance(10 * MS)
    assert list(sim.health) == [0, 0, 0, 0] and sim.pop_applied_faults() == []
    sim.advance(1 * MS)  # now 11 ms: the next step starts after 10.5 ms and sees the fault
    assert list(sim.health) == [Health.DEAD, 0, 0, 0]
    sim.advance(9 * MS)  # t = 20 ms: due at the end of the call, visible at once
    assert list(sim.health) == [Health.DEAD, Health.WEAK, 0, 0]
    assert sim.pop_applied_faults() == list(faults)
    sim.advance(100 * MS)
    assert sim.pop_applied_faults() == []  # logged once


def test_a_fault_between_two_steps_strikes_at_the_later_one():
    def body_after_fault_at(seconds):
        structure = square()
        faults = (ModuleFault("m1", seconds, "dead"),)
        sim = Simulator(
            structure,
            SimConfig(initial_position=(0, 0, 5), command_timeout=None, faults=faults),
            np.random.default_rng(0),
        )
        sim.set_command(hover_command(structure), 0)
        sim.advance(7 * MS)
        sim.advance(23 * MS)  # the batch is split at the fault
        return sim.state.body

    at_10, at_10_5, at_11 = (body_after_fault_at(t) for t in (0.010, 0.0105, 0.011))
    np.testing.assert_array_equal(at_10_5, at_11)
    assert not np.array_equal(at_10, at_11)


def test_reset_repairs_every_module_and_rearms_the_scripted_faults():
    faults = (ModuleFault("m3", 0.05, "stuck"),)
    sim = Simulator(
        square(), SimConfig(command_timeout=None, faults=faults), np.random.default_rng(0)
    )
    sim.advance(100 * MS)
    sim.inject_fault(ModuleFault("m1", sim.flight_time, "dead"))
    assert list(sim.health) == [Health.DEAD, 0, Health.STUCK, 0]
    sim.reset()
    assert sim.flight_time == 0.0 and list(sim.health) == [0, 0, 0, 0]
    np.testing.assert_array_equal(sim.available_max_thrusts, sim.structure.max_thrusts)
    assert sim.pending_faults == faults
    sim.advance(60 * MS)
    assert list(sim.health) == [0, 0, Health.STUCK, 0]


def test_a_later_fault_replaces_an_earlier_one_but_dead_is_final():
    sim = flying()
    sim.inject_fault(ModuleFault("m1", sim.flight_time, "weak", 0.5))
    sim.inject_fault(ModuleFault("m1", sim.flight_time, "weak", 0.8))
    assert sim.available_max_thrusts[0] == pytest.approx(48.0)  # of the nominal, not compounded
    sim.inject_fault(ModuleFault("m1", sim.flight_time, "dead"))
    with pytest.raises(FaultError, match="dead already"):
        sim.inject_fault(ModuleFault("m1", sim.flight_time, "weak", 0.5))
    # a scripted fault that comes due on a dead module changes nothing
    scripted = flying(faults=[ModuleFault("m2", 1.0, "dead"), ModuleFault("m2", 1.2, "weak", 0.5)])
    scripted.advance(300 * MS)
    assert scripted.health[1] == Health.DEAD and scripted.available_max_thrusts[1] == 0.0


def test_injected_faults_are_validated_against_the_structure_and_the_clock():
    sim = flying()
    with pytest.raises(FaultError, match="no module 'm9'.*m1, m2, m3, m4"):
        sim.inject_fault(ModuleFault("m9", sim.flight_time, "dead"))
    with pytest.raises(FaultError, match="in the past"):
        sim.inject_fault(ModuleFault("m1", 0.5, "dead"))
    sim.inject_fault(ModuleFault("m1", sim.flight_time + 0.05, "dead"))
    assert sim.health[0] == Health.HEALTHY and len(sim.pending_faults) == 1
    sim.advance(50 * MS)
    assert sim.health[0] == Health.DEAD


def test_a_fault_at_the_latest_time_bound_is_scheduled_not_an_overflow():
    # the ns count of MAX_FAULT_TIME fits an int64; past it the fault is refused before rounding
    sim = flying(faults=[ModuleFault("m2", MAX_FAULT_TIME, "dead")])
    sim.inject_fault(ModuleFault("m1", MAX_FAULT_TIME, "weak", 0.5))
    assert [f.module_id for f in sim.pending_faults] == ["m2", "m1"]
    assert sim.health[0] == Health.HEALTHY and sim.health[1] == Health.HEALTHY
    with pytest.raises(FaultError, match="MAX_FAULT_TIME"):
        parse_fault("m1:1e300:dead")


def test_scripted_faults_for_modules_the_structure_lacks_are_listed_not_applied():
    faults = (ModuleFault("m9", 0.1, "dead"), ModuleFault("m2", 0.1, "dead"))
    sim = Simulator(square(), SimConfig(faults=faults), np.random.default_rng(0))
    assert sim.unmatched_faults == faults[:1] and sim.pending_faults == faults[1:]


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (("", 1.0, "dead"), "module id"),
        (("m1", 1.0, "broken"), "one of dead, weak, stuck"),
        (("m1", -1.0, "dead"), ">= 0 s"),
        (("m1", math.nan, "dead"), ">= 0 s"),
        (("m1", 1e300, "dead"), "MAX_FAULT_TIME"),
        (("m1", MAX_FAULT_TIME * (1 + 1e-12), "dead"), "MAX_FAULT_TIME"),
        (("m1", 1.0, "weak", 1.0), r"\[0, 1\)"),
        (("m1", 1.0, "weak", -0.1), r"\[0, 1\)"),
        (("m1", 1.0, "weak", math.inf), r"\[0, 1\)"),
        (("m1", 1.0, "dead", 0.5), "takes no factor"),
    ],
)
def test_module_fault_rejects_bad_fields_with_the_reason(args, reason):
    with pytest.raises(FaultError, match=reason):
        ModuleFault(*args)


def test_parse_fault_reads_the_parameter_syntax():
    assert parse_fault("m03:5.0:dead") == ModuleFault("m03", 5.0, "dead")
    assert parse_fault(" m07 : 2.5 : weak : 0.4 ") == ModuleFault("m07", 2.5, "weak", 0.4)
    assert parse_fault("m1:0:stuck") == ModuleFault("m1", 0.0, "stuck")
    assert parse_faults(["", "m1:1:dead", "  "]) == (ModuleFault("m1", 1.0, "dead"),)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("m03", "id:time:kind"),
        ("m03:5.0:dead:0.1:9", "id:time:kind"),
        ("m03:soon:dead", "must be numbers"),
        ("m07:2.5:weak", "needs a factor"),
        ("m07:2.5:weak:x", "must be numbers"),
        ("m07:2.5:weak:1.5", r"'m07:2.5:weak:1.5': a weak fault needs a factor in \[0, 1\)"),
        ("m07:2.5:melted", "one of dead, weak, stuck"),
    ],
)
def test_parse_fault_rejects_bad_text_with_the_reason(text, reason):
    with pytest.raises(FaultError, match=reason):
        parse_fault(text)


def test_available_max_thrusts_of_each_health():
    available = available_max_thrusts(
        [10.0, 20.0, 30.0, 40.0], [0, 1, 2, 3], [1.0, 0.3, 1.0, 0.0], [0, 0, 7.5, 0]
    )
    np.testing.assert_allclose(available, [10.0, 6.0, 7.5, 0.0])


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 12))
def test_no_module_ever_exceeds_what_its_health_allows(seed, n):
    """Random structures, random fault sequences and random commands (some above max thrust):
    at every control period no thrust exceeds the available max thrust, dead modules give no
    force, stuck ones keep their frozen state, and the health codes follow the last fault.
    """
    rng = np.random.default_rng(seed)
    structure = FlightStructure(random_inventory(n, rng, 0.4), random_layout(n, rng), 0.4)
    config = SimConfig(initial_position=(0.0, 0.0, 1e3), command_timeout=None, max_speed=1e5)
    sim = Simulator(structure, config, np.random.default_rng(seed))
    ids = [module.id for module in structure.modules]
    frozen: dict[int, np.ndarray] = {}
    expected = np.zeros(n, dtype=int)
    for _ in range(12):
        if rng.random() < 0.5:
            index = int(rng.integers(n))
            kind = ("dead", "weak", "stuck")[int(rng.integers(3))]
            factor = float(rng.uniform(0.0, 0.99)) if kind == "weak" else 0.0
            fault = ModuleFault(ids[index], sim.flight_time, kind, factor)
            if expected[index] == Health.DEAD:
                with pytest.raises(FaultError):
                    sim.inject_fault(fault)
            else:
                sim.inject_fault(fault)
                expected[index] = fault.health
                frozen.pop(index, None)
                if kind == "stuck":
                    frozen[index] = sim.actuators[index].copy()
        command = np.column_stack(
            [
                rng.uniform(-0.6, 0.6, n),
                rng.uniform(-0.6, 0.6, n),
                rng.uniform(0.0, 1.5, n) * structure.max_thrusts,
            ]
        )
        sim.set_command(command, sim.time_ns)
        sim.advance(10 * MS)
        thrust = sim.actuators[:, 2]
        assert np.all(thrust <= sim.available_max_thrusts * (1 + 1e-12) + 1e-12)
        np.testing.assert_array_equal(sim.health, expected)
        dead = expected == Health.DEAD
        np.testing.assert_array_equal(sim.module_forces()[dead], 0.0)
        for index, state in frozen.items():
            np.testing.assert_allclose(sim.actuators[index], state, atol=1e-9)
