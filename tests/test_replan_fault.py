"""The fault path (issue 11 item 3) over DDS: the simulator kills a module, and
``modquad-replan-fault`` re-plans from the flying layout with it passive, printing the plan.

The installed simulator_node flies a 12-module structure in lockstep under a probe that answers
every /odom with hover commands; a scripted fault kills one module 0.1 s into the flight. The
one command then runs as its own process on the test's domain; every wait has a deadline.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from sim_helpers import (
    ros_env,  # noqa: E402
    start_simulator,  # noqa: E402
)
from test_simulator_faults import HoverProbe  # noqa: E402

from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_opt.planner import plan, PlannerSettings  # noqa: E402


@pytest.mark.parametrize("drop", [False, True])
def test_a_dead_module_is_replanned_passive_or_dropped(tmp_path, drop):
    modules = random_inventory(12, np.random.default_rng(2), 0.4)
    structure = plan(modules, PlannerSettings(seed=1)).structure
    dead = structure.modules[4].id
    sim = start_simulator(
        tmp_path,
        "replan_fault",
        time_mode="lockstep",
        initial_position=[0.0, 0.0, 3.0],
        faults=[f"{dead}:0.1:dead"],
    )
    probe = HoverProbe("replan_fault_probe", structure, "flying-1")
    out = tmp_path / "replan.json"
    command = ["modquad-replan-fault", "--max-moves", "3", "--timeout", "60", "--output", str(out)]
    if drop:
        command.append("--drop")
    try:
        # The probe keeps the lockstep flight going while the re-planner listens.
        replan = subprocess.Popen(
            command, env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        assert probe.spin_until(lambda: replan.poll() is not None, 120.0), "no answer in 120 s"
        text = replan.stdout.read()
        assert replan.returncode == 0, text + sim.log()
    finally:
        if replan.poll() is None:
            replan.kill()
        probe.close()
        assert sim.stop() == 0, sim.log()
    assert f"dead module(s): {dead} of 12" in text
    assert "Pareto front" in text and "docking sequence" in text
    section = json.loads(out.read_text())["reconfiguration"]
    assert section["moves"] <= 3
    if drop:
        assert section["removed"] == [dead] and section["passive"] == []
    else:
        assert section["passive"] == [dead] and section["removed"] == []
