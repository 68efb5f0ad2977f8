"""Simulator faults and bad input: NaN commands, timeouts, divergence, ground contact, reset."""

import numpy as np
import pytest
from sim_structures import lopsided, square

from modquad_sim.errors import CommandError, SimSettingsError, SimulationDivergedError
from modquad_sim.simulation import hover_command, SimConfig, Simulator

MS = 1_000_000


def simulator(structure=None, **settings):
    return Simulator(structure or square(), SimConfig(**settings), np.random.default_rng(0))


def test_nan_and_misshaped_commands_are_rejected_and_the_last_valid_one_is_held():
    sim = simulator()
    good = hover_command(sim.structure)
    sim.set_command(good, 0)
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(CommandError, match=r"NaN/inf .*module\(s\) \[3\]"):
        sim.set_command(bad, MS)
    with pytest.raises(CommandError, match=r"shape \(4, 3\)"):
        sim.set_command(good[:3], MS)
    np.testing.assert_array_equal(sim.command, good)
    assert sim.command_stamp_ns == 0


def test_stale_command_lets_the_thrust_decay_to_zero():
    sim = simulator(initial_position=(0.0, 0.0, 50.0), command_timeout=0.5)
    hover = hover_command(sim.structure)
    sim.set_command(hover, 0)
    sim.advance(500 * MS)  # the last step starts at 0.499 s: age <= timeout throughout
    np.testing.assert_allclose(sim.state.actuators[:, 2], hover[:, 2], rtol=1e-5)
    sim.advance(1 * MS)  # starts at age 0.5 s, not yet older than the timeout
    sim.advance(500 * MS)
    decayed = sim.state.actuators[:, 2]
    # the steps from 0.501 s to 1.001 s hold thrust command 0: first-order decay over 0.5 s
    np.testing.assert_allclose(decayed, hover[:, 2] * np.exp(-0.5 / 0.04), rtol=1e-4)
    assert sim.command_timed_out()
    sim.set_command(hover, sim.time_ns)
    assert not sim.command_timed_out()


def test_divergence_raises_a_named_error_and_keeps_the_last_good_state():
    sim = simulator(initial_position=(0.0, 0.0, 100.0), max_speed=1.0)
    with pytest.raises(SimulationDivergedError, match="speed"):
        sim.advance(1000 * MS)  # free fall passes 1 m/s after 0.102 s
    assert np.linalg.norm(sim.state.body[3:6]) <= 1.0
    assert sim.time_ns == 101 * MS


def test_structure_falls_to_the_ground_and_rests_then_lifts_off():
    sim = simulator(initial_position=(0.0, 0.0, 1.0), command_timeout=None)
    lowest = 1.0
    for _ in range(100):
        sim.advance(10 * MS)
        lowest = min(lowest, sim.state.body[2])
    assert lowest == 0.0
    np.testing.assert_array_equal(sim.state.body[3:6], 0.0)  # resting, not sliding or bouncing
    sim.set_command(hover_command(sim.structure) * 1.2, sim.time_ns)
    sim.advance(1000 * MS)
    assert sim.state.body[2] > 0.5


def test_reset_returns_to_the_initial_pose_at_rest_and_time_keeps_running():
    sim = simulator(lopsided(), initial_position=(1.0, 2.0, 0.0), initial_yaw=np.pi / 2)
    sim.set_command(hover_command(sim.structure) * 1.5, 0)
    sim.advance(300 * MS)
    assert sim.state.body[2] > 0.0
    sim.reset()
    np.testing.assert_allclose(sim.state.body[:3], [1.0, 2.0, 0.0])
    np.testing.assert_allclose(sim.state.body[6:10], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_array_equal(sim.state.actuators, 0.0)
    assert sim.command_stamp_ns is None
    assert sim.time_ns == 300 * MS


def test_durations_must_be_whole_steps_and_settings_are_checked():
    sim = simulator()
    with pytest.raises(SimSettingsError, match="multiple"):
        sim.advance(MS // 2)
    with pytest.raises(SimSettingsError, match="initial_position"):
        SimConfig(initial_position=(0.0, 0.0, -1.0))
    with pytest.raises(SimSettingsError, match="command_timeout"):
        SimConfig(command_timeout=0.0)


def test_same_seed_same_run():
    def trajectory(seed):
        sim = Simulator(lopsided(), SimConfig(), np.random.default_rng(seed))
        sim.set_command(hover_command(sim.structure) * 1.1, 0)
        out = []
        for _ in range(20):
            sim.advance(10 * MS)
            out.append(np.concatenate([sim.state.body, sim.measure()]))
        return np.array(out)

    np.testing.assert_array_equal(trajectory(5), trajectory(5))
    assert not np.array_equal(trajectory(5), trajectory(6))


def test_non_finite_state_is_divergence():
    from modquad_common.body_state import make_state
    from modquad_sim.dynamics import StructureBody
    from modquad_sim.simulation import SimParams, SimState, step

    structure = square()
    params = SimParams(StructureBody.from_structure(structure))
    state = SimState(make_state((0.0, 0.0, 5.0)), np.zeros((4, 3)))
    broken = SimState(state.body.copy(), state.actuators)
    broken.body[10] = np.nan
    with pytest.raises(SimulationDivergedError, match="no longer finite"):
        step(broken, np.zeros((4, 3)), params)
    far = SimState(make_state((2.0e5, 0.0, 5.0)), np.zeros((4, 3)))
    with pytest.raises(SimulationDivergedError, match="distance"):
        step(far, np.zeros((4, 3)), params)
