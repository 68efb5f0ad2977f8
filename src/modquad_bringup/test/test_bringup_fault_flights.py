"""Closed loop (ROS-free runner) with thrust limits, module faults and disturbances (issue 9).

The figures these tests bound are printed by ``benchmarks/bench_fault_flights.py`` (longer runs);
the flights here are short, each just long enough to show its point.
"""

import dataclasses

import numpy as np
import pytest

from modquad_bringup.runner import NO_NOISE, run, RunConfig, RunSettingsError
from modquad_common.health import Health
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import Gains
from modquad_ctrl.priority import Priority
from modquad_ctrl.trajectories import Hover, SixDof
from modquad_sim.disturbances import Disturbances, Payload
from modquad_sim.faults import ModuleFault
from modquad_sim.metrics import quaternion_angle

T_CELLS = np.array([[0, 0], [1, 0], [2, 0], [1, 1]])


def case1_block(scale: float = 1.0) -> FlightStructure:
    modules = tuple(
        dataclasses.replace(m, max_thrust=m.max_thrust * scale) for m in load_inventory("case1")
    )
    return FlightStructure(modules, np.array([[i % 6, i // 6] for i in range(30)]), 0.4)


@pytest.fixture(scope="module")
def case1():
    return case1_block()


def _errors(result):
    position = np.linalg.norm(result.states[:, 0:3] - result.reference_positions, axis=1)
    attitude = quaternion_angle(result.states[:, 6:10], result.reference_quaternions)
    return position, attitude


def test_thrust_limited_respects_the_limits_and_tracks_better_than_clipping():
    structure = case1_block(0.6)  # six_dof then asks some modules for more than they have
    results = {
        allocation: run(
            structure,
            SixDof(),
            RunConfig(duration=4.0, noise=NO_NOISE, allocation=allocation),
            np.random.default_rng(0),
        )
        for allocation in ("min_norm", "thrust_limited")
    }
    clipped, limited = results["min_norm"], results["thrust_limited"]
    assert clipped.over_limit_samples > 100
    assert limited.over_limit_samples == 0
    assert set(limited.statuses) == {"ok"}  # every demand was reachable within the limits
    assert limited.tracking.position_rms < clipped.tracking.position_rms
    assert limited.tracking.attitude_rms < 0.5 * clipped.tracking.attitude_rms


def _fault_run(structure, fault, duration=7.0):
    config = RunConfig(duration=duration, noise=NO_NOISE, faults=() if fault is None else (fault,))
    return run(structure, SixDof(), config, np.random.default_rng(0))


@pytest.fixture(scope="module")
def baseline(case1):
    return _fault_run(case1, None)


@pytest.mark.parametrize(
    "fault",
    [
        ModuleFault("m01", 5.0, "dead"),
        ModuleFault("m01", 5.0, "weak", 0.5),
        ModuleFault("m01", 5.0, "stuck"),
    ],
    ids=["dead", "weak", "stuck"],
)
def test_rim_module_fault_keeps_tracking(case1, baseline, fault):
    result = _fault_run(case1, fault)
    t = result.times
    assert result.health[t < 5.0 - 1e-9, 0].max() == Health.HEALTHY
    assert np.all(result.health[t >= 5.0 - 1e-9, 0] == fault.health)
    assert set(result.statuses) == {"ok"}  # re-allocated, everything still reachable
    assert result.over_limit_samples == 0
    p, a = _errors(result)
    p0, a0 = _errors(baseline)
    after = t >= 5.0 - 1e-9
    # tracking as without the fault to within 2 mm and 0.2 deg (six_dof's own error is ~25 mm)
    assert np.abs(p[after] - p0[after]).max() < 2e-3
    assert np.degrees(a[after].max()) < np.degrees(a0.max()) + 0.2
    if fault.kind == "dead":
        assert np.all(result.commands[after, 0, 2] == 0.0)  # nothing is asked of a dead module


@pytest.mark.parametrize("priority", ["torque_first", "weight_first"])
def test_weight_not_carried_descends_level(case1, priority):
    # all weak at 50 %: 900 N of the 990 N weight (case1 hovers at 55 % of its max thrust).
    # torque_first keeps the attitude exactly; weight_first keeps the most weight support and
    # spends its margin (5 %) on the torque: level to 2 deg (1.2 measured,
    # benchmarks/bench_priority_order.py, flight F1) and a descent no faster
    faults = tuple(ModuleFault(m.id, 1.0, "weak", 0.5) for m in case1.modules)
    result = run(
        case1,
        Hover((0.0, 0.0, 5.0)),
        RunConfig(duration=3.0, noise=NO_NOISE, faults=faults, priority=Priority(priority)),
        np.random.default_rng(0),
    )
    t = result.times
    after = t >= 1.0 - 1e-9
    assert set(np.array(result.statuses)[after]) == {"weight_not_carried"}
    assert set(np.array(result.statuses)[~after]) == {"ok"}
    _, attitude = _errors(result)
    level = 0.1 if priority == "torque_first" else 2.0
    assert np.degrees(attitude[t >= 1.5].max()) < level  # level
    vz = result.states[:, 5]
    assert vz[-1] < -1.0 and result.states[-1, 2] < 4.0  # descending
    assert result.over_limit_samples == 0
    assert np.all(np.isfinite(result.commands))


def test_t_structure_losing_its_stem_is_under_actuated_and_cuts_thrust():
    structure = FlightStructure(load_inventory("five_equal")[:4], T_CELLS, 0.4)
    fault = ModuleFault(structure.modules[3].id, 1.0, "dead")
    result = run(
        structure,
        Hover((0.0, 0.0, 5.0)),
        RunConfig(duration=1.5, noise=NO_NOISE, faults=(fault,)),
        np.random.default_rng(0),
    )
    t = result.times
    after = t >= 1.0 - 1e-9
    assert set(np.array(result.statuses)[after]) == {"under_actuated"}
    assert np.all(np.isfinite(result.commands)) and np.all(np.isfinite(result.states))
    np.testing.assert_array_equal(result.commands[after, :, 2], 0.0)  # the safe action: thrust cut
    assert result.states[-1, 5] < 0.0  # falling


def test_constant_wind_is_rejected_by_the_integral(case1):
    wind = Disturbances(wind_force=(20.0, 0.0, 0.0))
    residual = {}
    for ratio in (0.0, 0.5):
        gains = Gains(integral_ratio=ratio, integral_limit=0.5)
        config = RunConfig(duration=8.0, noise=NO_NOISE, gains=gains, disturbances=wind)
        result = run(case1, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
        residual[ratio] = np.linalg.norm(result.states[-1, 0:3] - result.reference_positions[-1])
    # PD: the steady offset F / (M wp^2); with the integral a small fraction of it
    assert residual[0.0] == pytest.approx(20.0 / (case1.total_mass * 4.0), rel=0.02)
    assert residual[0.5] < 0.05 * residual[0.0]


def test_payload_step_is_carried(case1):
    payload = Disturbances(payload=Payload(10.0, (0.1, 0.1, 0.2), 1.0))
    gains = Gains(integral_ratio=0.5, integral_limit=0.5)
    config = RunConfig(duration=8.0, noise=NO_NOISE, gains=gains, disturbances=payload)
    result = run(case1, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
    sag = result.reference_positions[:, 2] - result.states[:, 2]
    pd_sag = 10.0 * 9.81 / (case1.total_mass * 4.0)
    assert 0.3 * pd_sag < sag.max() < pd_sag  # it sags, less than PD's steady sag
    assert abs(sag[-1]) < 0.5 * sag.max()  # and climbs back


def test_a_fault_for_an_unknown_module_is_rejected(case1):
    with pytest.raises(RunSettingsError, match="m99"):
        run(
            case1,
            Hover(),
            RunConfig(duration=0.1, faults=(ModuleFault("m99", 0.0, "dead"),)),
            np.random.default_rng(0),
        )


def test_an_unchanged_module_states_sample_does_not_re_prepare_the_allocation(case1, monkeypatch):
    """The node's per-message path (updated_availability): a /module_states sample that changes
    nothing the allocation uses keeps the availability object, so the allocator's per-availability
    preparation (sub-allocator, limits) is not redone each cycle; any relevant change is seen.
    """
    from modquad_common.body_state import make_state
    from modquad_ctrl.controller import Controller, ControlParams
    from modquad_ctrl.fault_tolerant import FaultTolerantAllocator, updated_availability

    prepared = []
    original = FaultTolerantAllocator._prepare
    monkeypatch.setattr(
        FaultTolerantAllocator,
        "_prepare",
        lambda self, availability: (prepared.append(availability), original(self, availability)),
    )
    rng = np.random.default_rng(3)
    n = case1.n
    available = case1.max_thrusts.copy()
    health = np.zeros(n, dtype=np.int64)
    health[1], available[1] = Health.WEAK, 0.5 * available[1]
    health[2] = Health.STUCK
    actuators = np.column_stack(
        (rng.uniform(-0.1, 0.1, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(1.0, 3.0, n))
    )
    controller = Controller(ControlParams.from_structure(case1), Gains())
    reference = Hover((0.0, 0.0, 1.0)).sample(0.0)
    state = make_state(reference.position, np.zeros(3), reference.quaternion, np.zeros(3))

    def sample(actuator_states, limits=available, codes=health):
        availability = updated_availability(
            controller.availability, limits.copy(), codes.copy(), actuator_states
        )
        controller.set_availability(availability)
        controller.step(state, reference, 0.01)
        return availability

    first = sample(actuators)
    assert len(prepared) == 1
    for _ in range(5):  # the healthy and weak modules' actuators move: nothing relevant changes
        moved = actuators.copy()
        moved[[0, 1, 3]] += rng.uniform(-0.05, 0.05, (3, 3))
        assert sample(moved) is first
    assert len(prepared) == 1
    stuck_moved = actuators.copy()
    stuck_moved[2, 2] += 0.1
    weaker = available.copy()
    weaker[1] *= 0.5
    dead = health.copy()
    dead[4] = Health.DEAD
    changes = [
        sample(stuck_moved),  # another frozen force
        sample(stuck_moved, limits=weaker),
        sample(stuck_moved, limits=weaker, codes=dead),
    ]
    assert all(a is not first for a in changes) and len(prepared) == 4
    np.testing.assert_array_equal(changes[-1].health, dead)
