"""Digests of seeded simulator runs: a speed-up of the simulator core must leave them unchanged.

Flies seeded closed-loop runs (``modquad_bringup.runner.run``, what ``modquad-fly`` flies) that
cover the simulator core's paths -- n = 30 hover with measurement noise, a six-DoF flight in wind,
gusts and a payload step, a flight from the ground with rate-limited actuators and scripted
faults, and the :class:`Simulator` alone through command time-outs and an injected fault -- and
prints the SHA-256 of the bytes of every output array (states, measurements, actuators,
commands, ...) and of the metrics. Run it on two checkouts and compare the output byte for byte::

    source ros2_ws/env.sh && python benchmarks/sim_digest.py > after.txt
    (cd /path/to/before && source ros2_ws/env.sh && python benchmarks/sim_digest.py) > before.txt
    cmp before.txt after.txt

No timing here: the per-period cost is ``bench_sim.py --period``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
import sys

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_sim import block  # noqa: E402

from modquad_bringup.runner import run, RunConfig  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_ctrl.trajectories import make_trajectory  # noqa: E402
from modquad_sim.actuators import ActuatorParams  # noqa: E402
from modquad_sim.disturbances import Disturbances, GustParams, Payload  # noqa: E402
from modquad_sim.faults import ModuleFault  # noqa: E402
from modquad_sim.simulation import hover_command, SimConfig, Simulator  # noqa: E402


def digest(value) -> str:
    """SHA-256 (16 hex digits) of an array's dtype, shape and bytes, or of a value's repr."""
    if isinstance(value, np.ndarray):
        data = f"{value.dtype}{value.shape}".encode() + np.ascontiguousarray(value).tobytes()
    else:
        data = repr(value).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def flights():
    """(name, structure, trajectory name, RunConfig, seed) of the seeded closed-loop runs."""
    case1 = block(load_inventory("case1"), 6)
    five = block(load_inventory("five_equal"), 3)
    windy = Disturbances(
        wind_force=(1.5, -0.5, 0.0),
        wind_torque=(0.0, 0.1, 0.0),
        gust=GustParams(force_std=(1.0, 1.0, 0.3), torque_std=(0.05, 0.05, 0.02)),
        payload=Payload(1.5, (0.01, 0.01, 0.02), time=1.0),
    )
    faults = (
        ModuleFault("m1", 0.8, "stuck"),
        ModuleFault("m3", 1.2, "weak", 0.5),
        ModuleFault("m4", 1.6, "dead"),
    )
    limited = ActuatorParams(thrust_rate_limit=80.0, angle_rate_limit=3.0)
    return [
        ("case1 hover", case1, "hover", RunConfig(duration=3.0), 0),
        ("case1 six_dof windy", case1, "six_dof", RunConfig(duration=3.0, disturbances=windy), 1),
        (
            "five circle ground, rate limits, faults",
            five,
            "circle",
            RunConfig(duration=3.0, start="ground", actuators=limited, faults=faults),
            2,
        ),
    ]


def simulator_alone() -> dict[str, np.ndarray]:
    """The Simulator through command time-outs, an injected fault and a reset (seeded)."""
    structure = block(load_inventory("case1"), 6)
    config = SimConfig(
        initial_position=(0.0, 0.0, 2.0),
        command_timeout=0.05,
        disturbances=Disturbances(gust=GustParams(force_std=(0.5, 0.5, 0.5))),
    )
    sim = Simulator(structure, config, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    command = hover_command(structure)
    bodies, actuators, measured = [], [], []
    for k in range(120):
        if k % 20 < 10:  # commands for 10 periods, then silence past the time-out
            noisy = command + 0.05 * rng.standard_normal(command.shape)
            sim.set_command(noisy, sim.time_ns)
        if k == 60:
            sim.inject_fault(ModuleFault(structure.modules[2].id, sim.flight_time, "dead"))
        sim.advance(10_000_000)
        state = sim.state
        bodies.append(state.body)
        actuators.append(state.actuators)
        measured.append(sim.measure())
    sim.reset()
    return {
        "bodies": np.array(bodies),
        "actuators": np.array(actuators),
        "measured": np.array(measured),
        "forces": sim.module_forces(),
        "after_reset": sim.state.body,
    }


def main() -> None:
    for name, structure, trajectory, config, seed in flights():
        result = run(structure, make_trajectory(trajectory), config, np.random.default_rng(seed))
        for field in dataclasses.fields(result):
            value = getattr(result, field.name)
            print(f"{name} | {field.name}: {digest(value)}")
    for key, value in simulator_alone().items():
        print(f"Simulator alone | {key}: {digest(value)}")


if __name__ == "__main__":
    main()
