"""The disturbance contract: every kind of the one table (``disturbances.DISTURBANCES``) follows
:class:`~modquad_sim.disturbances.Disturbance`, and the simulator treats any implementation
alike, including one it has never heard of (``Disturbances.others``).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from sim_structures import lopsided

from modquad_sim import disturbances as disturbances_package
from modquad_sim.disturbances import DISTURBANCES, Disturbances, GustParams, Payload, Wind
from modquad_sim.dynamics import StructureBody
from modquad_sim.errors import SimSettingsError
from modquad_sim.simulation import SimConfig, Simulator

MS = 1_000_000
#: One active example of each kind (a kind added to the table needs one here: the first test).
EXAMPLES = {
    "wind": Wind((1.5, -0.5, 0.2), (0.01, 0.0, -0.02)),
    "gust": GustParams(force_std=(1.0, 0.5, 0.2), torque_std=(0.01, 0.02, 0.0)),
    "payload": Payload(2.0, (0.01, 0.02, 0.03), 0.05),
}


def declared_kinds() -> set[type]:
    """Every class of the disturbances package that has the contract's two methods (the
    contract's Protocol itself aside).
    """
    found = set()
    for info in pkgutil.iter_modules(
        disturbances_package.__path__, disturbances_package.__name__ + "."
    ):
        module = importlib.import_module(info.name)
        for _, value in inspect.getmembers(module, inspect.isclass):
            implements = all(
                callable(getattr(value, name, None)) for name in ("start", "check_step")
            )
            protocol = getattr(value, "_is_protocol", False)
            if value.__module__ == module.__name__ and implements and not protocol:
                found.add(value)
    return found


def test_every_kind_is_registered_and_has_an_example():
    assert declared_kinds() == set(DISTURBANCES.values())
    assert set(EXAMPLES) == set(DISTURBANCES)
    for name, example in EXAMPLES.items():
        assert type(example) is DISTURBANCES[name]


@pytest.mark.parametrize("name", sorted(DISTURBANCES))
def test_each_kind_keeps_the_process_contract(name):
    disturbance = EXAMPLES[name]
    disturbance.check_step(MS)
    start = 7 * MS
    runs = []
    for _ in range(2):  # the same draws for the same seed
        body = StructureBody.from_structure(lopsided())
        process = disturbance.start(start, np.random.default_rng(3))
        seen = []
        for now in range(start, start + 200 * MS, MS):
            due = process.next_event_ns
            assert due is None or due >= start
            if due is not None and due <= now:
                body_after = process.apply_due(now, body)
                assert isinstance(body_after, StructureBody)
                assert process.next_event_ns is None or process.next_event_ns > now
                np.testing.assert_array_equal(body_after.positions, body.positions)
                body = body_after
            wrench = process.wrench
            if wrench is not None:
                assert wrench.shape == (6,) and np.all(np.isfinite(wrench))
                seen.append(wrench.copy())
        runs.append((seen, body.mass))
    assert len(runs[0][0]) == len(runs[1][0]) and runs[0][1] == runs[1][1]
    for a, b in zip(runs[0][0], runs[1][0], strict=True):
        np.testing.assert_array_equal(a, b)


class SteppedTorque:
    """A test disturbance the simulator has never heard of: a yaw torque from ``time`` on."""

    def __init__(self, torque: float, time_ns: int) -> None:
        self.torque, self.time_ns = torque, time_ns

    def check_step(self, step_ns: int) -> None:
        if self.time_ns % step_ns:
            raise SimSettingsError("the torque step must fall on a physics step")

    def start(self, start_ns: int, rng: np.random.Generator) -> SteppedTorqueProcess:
        return SteppedTorqueProcess(self.torque, start_ns + self.time_ns)


class SteppedTorqueProcess:
    """No wrench until the step, then the torque about structure z (N m)."""

    def __init__(self, torque: float, due_ns: int) -> None:
        self.torque = torque
        self.wrench: np.ndarray | None = None
        self.next_event_ns: int | None = due_ns

    def apply_due(self, now_ns: int, body: StructureBody) -> StructureBody:
        self.wrench = np.array([0.0, 0.0, 0.0, 0.0, 0.0, self.torque])
        self.next_event_ns = None
        return body


def test_an_unknown_disturbance_in_others_acts_like_the_shipped_ones():
    config = SimConfig(
        gravity=0.0,
        command_timeout=None,
        initial_position=(0.0, 0.0, 50.0),
        disturbances=Disturbances(
            wind_force=(1.0, 0.0, 0.0), others=(SteppedTorque(0.5, 30 * MS),)
        ),
    )
    sim = Simulator(lopsided(), config, np.random.default_rng(0))
    sim.advance(29 * MS)
    np.testing.assert_array_equal(sim.external_wrench, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(sim.state.body[10:13], 0.0)  # no torque yet
    sim.advance(MS)
    np.testing.assert_array_equal(sim.external_wrench, [1.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    sim.advance(100 * MS)
    assert sim.state.body[12] != 0.0  # the yaw torque spins the body up
    with pytest.raises(SimSettingsError, match="must fall on a physics step"):
        SimConfig(disturbances=Disturbances(others=(SteppedTorque(0.5, 1),)))
    with pytest.raises(SimSettingsError, match="others must be Disturbance implementations"):
        Disturbances(others=("windy",))
