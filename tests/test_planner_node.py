"""planner_node over DDS: the installed executable as its own process, driven with rclpy.

Checks answers against the core (same method and seed -> the same layout and fitness), the
latched topics, every invalid request class, parameter validation, concurrency (parameters
answered during a plan, a second plan refused), the action's feedback and cancel, structure
files, the ``modquad-plan --service`` client, and a clean Ctrl-C.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import signal
import subprocess

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")

from action_msgs.msg import GoalStatus  # noqa: E402
from geometry_msgs.msg import Vector3  # noqa: E402
from process_helpers import find_executable  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from modquad_common.inventory import load_inventory, MAX_MODULES  # noqa: E402
from modquad_common.limits import (  # noqa: E402
    MAX_MAX_THRUST,
    MAX_MODULE_INERTIA,
    MAX_MODULE_MASS,
    MIN_MAX_THRUST,
    MIN_MODULE_INERTIA,
    MIN_MODULE_MASS,
)
from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_common.ros.qos import LATCHED_QOS  # noqa: E402
from modquad_common.ros.structure_msgs import modules_to_msgs, structure_from_msg  # noqa: E402
from modquad_common.structure import FlightStructure, is_collinear  # noqa: E402
from modquad_msgs.action import PlanStructure as PlanStructureAction  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import Module as ModuleMsg  # noqa: E402
from modquad_msgs.srv import PlanStructure  # noqa: E402
from modquad_opt.model.fitness import structure_fitness  # noqa: E402
from modquad_opt.planner import plan, PlannerSettings  # noqa: E402
from modquad_opt.ros.planner_node import PARAMETERS  # noqa: E402
from modquad_opt.structure_file import load_structure_file, save_result  # noqa: E402

TIMEOUT = 20.0  # s, for any single answer that should come at once
SIX = random_inventory(6, np.random.default_rng(11), 0.4)
#: Enough modules that ga1 runs past a few seconds of time limit (~0.15 s per generation here).
LARGE = random_inventory(MAX_MODULES, np.random.default_rng(1), 0.4)


def plan_request(modules=SIX, method="default", seed=5, time_limit=0.0):
    msgs = modules if modules and isinstance(modules[0], ModuleMsg) else modules_to_msgs(modules)
    return PlanStructure.Request(
        modules=list(msgs), method=method, seed=seed, time_limit=time_limit
    )


def param_value(value) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, list):
        return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)


def installed_config():
    path = (
        find_executable("modquad_opt", "planner_node").parents[2]
        / "share"
        / "modquad_opt"
        / "config"
        / "planner.yaml"
    )
    assert path.is_file(), f"{path} not installed"
    return path


# ---------------------------------------------------------------- process-level behaviour
# These start their own short-lived nodes under other names, before the shared node below starts.

SIDE_NODE_ARGS = (
    "--ros-args",
    "-r",
    "__node:=planner_side_check",
    "-r",
    "/plan_structure:=/plan_structure_side_check",
    "-r",
    "/flight_structure:=/flight_structure_side_check",
    "-r",
    "/structure_markers:=/structure_markers_side_check",
)


def test_ctrl_c_exits_cleanly(start_executable):
    process = start_executable("modquad_opt", "planner_node", *SIDE_NODE_ARGS)
    assert process.wait_for_output("ready", TIMEOUT), process.output()
    assert process.stop() == 0
    assert "Traceback" not in process.output()


def test_ctrl_c_during_a_plan_answers_the_client_and_exits(start_executable, ros):
    process = start_executable("modquad_opt", "planner_node", *SIDE_NODE_ARGS)
    client = ros.node.create_client(PlanStructure, "/plan_structure_side_check")
    try:
        assert client.wait_for_service(timeout_sec=TIMEOUT), process.output()
        future = client.call_async(
            plan_request(modules=LARGE, method="ga1", seed=2, time_limit=30.0)
        )
        assert ros.spin_until(
            lambda: f"planning {MAX_MODULES} modules" in process.output(), TIMEOUT
        ), process.output()
        os.kill(process.pid, signal.SIGINT)
        response = ros.result(future, TIMEOUT)
        assert not response.success and "shutting down" in response.message
        assert process.popen.wait(timeout=TIMEOUT) == 0
        assert "Traceback" not in process.output() and "exception" not in process.output().lower()
    finally:
        ros.node.destroy_client(client)


def test_bad_startup_parameter_exits_with_the_reason(start_executable):
    process = start_executable(
        "modquad_opt", "planner_node", *SIDE_NODE_ARGS, "-p", "method:=annealing"
    )
    assert process.popen.wait(timeout=TIMEOUT) == 2
    assert "unknown method 'annealing'" in process.output()
    assert "Traceback" not in process.output()


def test_config_file_matches_the_declared_defaults():
    document = yaml.safe_load(installed_config().read_text())
    values = document["planner_node"]["ros__parameters"]
    assert values == {name: default for name, (default, _) in PARAMETERS.items()}


def test_structure_file_at_start_is_published_and_a_bad_one_stops_the_node(
    start_executable, ros, tmp_path
):
    saved = plan(load_inventory("five_equal"), PlannerSettings(method="default", seed=2))
    path = save_result(saved, tmp_path / "five.json")
    process = start_executable(
        "modquad_opt",
        "planner_node",
        *SIDE_NODE_ARGS,
        "-p",
        f"structure_dirs:=['{tmp_path}']",
        "-p",
        f"structure_file:={path}",
    )
    structures = []
    sub = ros.node.create_subscription(
        FlightStructureMsg, "/flight_structure_side_check", structures.append, LATCHED_QOS
    )
    try:
        assert ros.spin_until(lambda: structures, TIMEOUT), process.output()
    finally:
        ros.node.destroy_subscription(sub)
    assert structure_from_msg(structures[0]).aim.tolist() == saved.structure.aim.tolist()
    assert structures[0].fitness == pytest.approx(saved.fitness, rel=1e-12)
    assert process.stop() == 0
    document = path.read_text().replace('"aim": [', '"aim": [[0, 0, 0, 0], ', 1)
    (tmp_path / "bad.json").write_text(document)
    bad = start_executable(
        "modquad_opt",
        "planner_node",
        *SIDE_NODE_ARGS,
        "-p",
        f"structure_dirs:=['{tmp_path}']",
        "-p",
        f"structure_file:={tmp_path / 'bad.json'}",
    )
    assert bad.popen.wait(timeout=TIMEOUT) == 2
    assert "bad.json" in bad.output() and "Traceback" not in bad.output()


# ---------------------------------------------------------------- conversions (no DDS)


def test_structure_message_round_trip_and_inconsistent_messages():
    from builtin_interfaces.msg import Time

    from modquad_common.errors import AsymmetricLinkError
    from modquad_common.ros.structure_msgs import StructureMessageError
    from modquad_opt.ros.conversions import markers, structure_to_msg

    result = plan(SIX, PlannerSettings(method="default", seed=5))
    msg = structure_to_msg(result, Time(sec=3), "id-1")
    back = structure_from_msg(msg)
    np.testing.assert_array_equal(back.cells, result.structure.cells)
    np.testing.assert_allclose(back.positions, result.structure.positions, atol=1e-15)
    bare = structure_to_msg(
        result.structure, Time(sec=3), "id-2", lambda1=1.0, lambda2=1.0, method="file"
    )
    assert bare.fitness == pytest.approx(result.fitness, rel=1e-12) and bare.seed == -1
    msg.positions[2].x += 1e-4  # 0.1 mm off the AIM's layout
    with pytest.raises(StructureMessageError, match="disagree with the AIM"):
        structure_from_msg(msg)
    msg = structure_to_msg(result, Time(sec=3), "id-1")
    msg.aim = list(msg.aim)[:-4]
    with pytest.raises(StructureMessageError, match="24"):
        structure_from_msg(msg)
    msg = structure_to_msg(result, Time(sec=3), "id-1")
    aim = np.asarray(msg.aim).reshape(6, 4)
    i, p = np.argwhere(aim > 0)[0]
    aim[i, p] = 0  # one side of a link removed
    msg.aim = [int(v) for v in aim.reshape(-1)]
    with pytest.raises(AsymmetricLinkError):
        structure_from_msg(msg)
    equal = markers(plan(load_inventory("five_equal"), PlannerSettings(seed=0)).structure, Time())
    cubes = [m for m in equal.markers if m.type == Marker.CUBE]
    assert len(cubes) == 5 and len({(c.color.r, c.color.g, c.color.b) for c in cubes}) == 1
    assert all(c.scale.x == pytest.approx(0.95 * 0.4) for c in cubes)


# ---------------------------------------------------------------- the shared node


@pytest.fixture(scope="module")
def structure_dir(tmp_path_factory):
    """The one directory the shared node may read structure files from (structure_dirs)."""
    return tmp_path_factory.mktemp("structures")


@pytest.fixture(scope="module")
def planner(start_executable_module, ros, structure_dir):
    process = start_executable_module(
        "modquad_opt",
        "planner_node",
        "--ros-args",
        "--params-file",
        str(installed_config()),
        "-p",
        f"structure_dirs:=['{structure_dir}']",
    )
    client = ros.node.create_client(PlanStructure, "/plan_structure")
    if not client.wait_for_service(timeout_sec=TIMEOUT):
        pytest.fail(f"/plan_structure did not appear within {TIMEOUT} s:\n{process.output()}")
    ros.plan_client = client
    ros.action_client = ActionClient(ros.node, PlanStructureAction, "/plan_structure")
    ros.get_client = ros.node.create_client(GetParameters, "/planner_node/get_parameters")
    ros.set_client = ros.node.create_client(SetParameters, "/planner_node/set_parameters")
    yield process
    ros.action_client.destroy()
    assert process.stop() == 0, process.output()
    assert "Traceback" not in process.output(), process.output()


def call_plan(ros, request, timeout=TIMEOUT):
    return ros.call(ros.plan_client, request, timeout)


def set_parameter(ros, name, value):
    request = SetParameters.Request(parameters=[Parameter(name=name, value=param_value(value))])
    return ros.call(ros.set_client, request, TIMEOUT).results[0]


def get_parameters(ros, *names):
    response = ros.call(ros.get_client, GetParameters.Request(names=list(names)), TIMEOUT)
    return [rclpy.parameter.parameter_value_to_python(v) for v in response.values]


@pytest.mark.parametrize("method", ["default", "ga1"])
def test_six_modules_plan_matches_the_core(ros, planner, method):
    response = call_plan(ros, plan_request(method=method, seed=5))
    assert response.success, response.message
    msg = response.structure
    assert msg.over_actuated and msg.method == method and msg.seed == 5
    # Decode the AIM with the core: the positions must be the ones it implies.
    aim = np.asarray(msg.aim).reshape(6, 4)
    decoded = FlightStructure.from_aim(SIX, aim, msg.module_size)
    positions = np.array([(p.x, p.y, p.z) for p in msg.positions])
    np.testing.assert_allclose(positions, decoded.positions, atol=1e-12)
    assert not is_collinear(decoded.cells)
    np.testing.assert_allclose(np.reshape(msg.total_inertia, (3, 3)), decoded.inertia, rtol=1e-12)
    # The same method and seed in-process give the same answer (node defaults: l 0.4, lambdas 1).
    core = plan(SIX, PlannerSettings(method=method, seed=5))
    assert msg.fitness == pytest.approx(core.fitness, rel=1e-12, abs=0.0)
    np.testing.assert_array_equal(aim, core.structure.aim)
    assert response.evaluations == core.evaluations
    np.testing.assert_allclose(
        response.best_fitness_per_generation, core.best_fitness_history, rtol=1e-12
    )
    assert msg.hover_thrust_margin == pytest.approx(core.hover_margin, rel=1e-9)
    assert msg.condition_number == pytest.approx(core.condition, rel=1e-9)
    assert response.stopped_by == core.stopped_by and response.generations == core.generations
    assert response.planning_time > 0


def test_replan_from_the_given_and_the_last_published_structure(ros, planner):
    """Re-planning requests (issue 11): the front, the sequence and the moves come back."""
    twelve = random_inventory(12, np.random.default_rng(4), 0.4)
    first = call_plan(ros, plan_request(modules=twelve, seed=3))
    assert first.success, first.message
    assert first.moves == -1 and not first.pareto_front
    fewer = [m for m in twelve if m.id != twelve[5].id]
    request = plan_request(modules=fewer, seed=3, method="")  # a re-plan's method: reconfigure
    request.source = PlanStructure.Request.SOURCE_LAST_PUBLISHED
    request.max_moves = 2
    request.pareto = True
    last = call_plan(ros, request, timeout=60.0)
    assert last.success, last.message
    assert 0 <= last.moves <= 2 and len(last.structure.modules) == 11
    front = [(p.moves, p.fitness) for p in last.pareto_front]
    assert [m for m, _ in front] == sorted({m for m, _ in front})
    assert all(b[1] > a[1] for a, b in zip(front, front[1:], strict=False))
    drops = [s.module_id for s in last.docking_sequence if s.kind == "drop"]
    assert drops == [twelve[5].id]
    assert sum(s.kind == "move" for s in last.docking_sequence) >= last.moves
    assert all(len(p.cells) == 2 * 11 for p in last.pareto_front)
    # The same from the structure given in the request.
    request.source = PlanStructure.Request.SOURCE_GIVEN
    request.current_structure = first.structure
    given = call_plan(ros, request, timeout=60.0)
    assert given.success, given.message
    assert given.structure.fitness == pytest.approx(last.structure.fitness, rel=1e-12)
    request.source = 7
    assert "unknown source" in call_plan(ros, request).message


def test_late_subscriber_receives_the_structure_and_markers(ros, planner):
    response = call_plan(ros, plan_request(seed=8))
    assert response.success, response.message
    structures, marker_arrays = [], []
    sub_s = ros.node.create_subscription(
        FlightStructureMsg, "/flight_structure", structures.append, LATCHED_QOS
    )
    sub_m = ros.node.create_subscription(
        MarkerArray, "/structure_markers", marker_arrays.append, LATCHED_QOS
    )
    try:
        assert ros.spin_until(lambda: structures and marker_arrays, TIMEOUT), "nothing latched"
    finally:
        ros.node.destroy_subscription(sub_s)
        ros.node.destroy_subscription(sub_m)
    msg = structures[-1]
    assert msg.structure_id == response.structure.structure_id
    assert list(msg.aim) == list(response.structure.aim)
    structure = structure_from_msg(msg)
    markers = marker_arrays[-1].markers
    assert markers[0].action == Marker.DELETEALL
    cubes = [m for m in markers if m.type == Marker.CUBE]
    texts = [m for m in markers if m.type == Marker.TEXT_VIEW_FACING]
    assert {m.ns for m in markers} == {"layout"} and {m.header.frame_id for m in markers} == {
        "world"
    }
    assert [t.text for t in texts] == [m.id for m in SIX]
    np.testing.assert_allclose(
        [(c.pose.position.x, c.pose.position.y) for c in cubes], structure.positions[:, :2]
    )
    # Coloured by mass: red grows and blue falls with mass, lightest bluest, heaviest reddest.
    order = np.argsort(structure.masses)
    reds = np.array([cubes[i].color.r for i in order])
    blues = np.array([cubes[i].color.b for i in order])
    assert np.all(np.diff(reds) > 0) and np.all(np.diff(blues) < 0)


def _module(i, mass=2.0, inertia=(0.05, 0.05, 0.03), max_thrust=60.0, name=None):
    return ModuleMsg(
        id=name or f"m{i}",
        mass=mass,
        inertia=Vector3(x=inertia[0], y=inertia[1], z=inertia[2]),
        max_thrust=max_thrust,
    )


INVALID = {
    "empty": (plan_request(modules=[]), "empty"),
    "two modules": (plan_request(modules=[_module(1), _module(2)]), "fewer than 3"),
    "NaN mass": (
        plan_request(modules=[_module(1), _module(2, mass=math.nan), _module(3)]),
        "'m2': mass must be finite",
    ),
    "inf inertia": (
        plan_request(modules=[_module(1), _module(2), _module(3, inertia=(0.05, math.inf, 0.03))]),
        "'m3': inertia[1] must be finite",
    ),
    "zero mass": (
        plan_request(modules=[_module(1, mass=0.0), _module(2), _module(3)]),
        f"'m1': mass must be in [{MIN_MODULE_MASS:g}, {MAX_MODULE_MASS:g}] kg",
    ),
    "negative inertia": (
        plan_request(modules=[_module(1), _module(2, inertia=(-0.05, 0.05, 0.03)), _module(3)]),
        f"'m2': inertia[0] must be in [{MIN_MODULE_INERTIA:g}, {MAX_MODULE_INERTIA:g}] kg m^2",
    ),
    "negative max thrust": (
        plan_request(modules=[_module(1), _module(2), _module(3, max_thrust=-1.0)]),
        f"'m3': max_thrust must be in [{MIN_MAX_THRUST:g}, {MAX_MAX_THRUST:g}] N",
    ),
    "duplicate ids": (
        plan_request(modules=[_module(1), _module(2), _module(3, name="m1")]),
        "duplicate module id 'm1'",
    ),
    "too many": (
        plan_request(modules=[_module(i) for i in range(MAX_MODULES + 1)]),
        f"at most {MAX_MODULES}",
    ),
    "unknown method": (plan_request(method="annealing"), "unknown method 'annealing'"),
    "NaN time limit": (plan_request(time_limit=math.nan), "time_limit must be finite"),
}


@pytest.mark.parametrize("case", list(INVALID))
def test_invalid_request_is_refused_and_the_next_one_succeeds(ros, planner, case):
    request, reason = INVALID[case]
    response = call_plan(ros, request)
    assert not response.success
    assert reason in response.message
    valid = call_plan(ros, plan_request(seed=1))
    assert valid.success, valid.message
    if case != "empty":  # an empty request is a probe (service_client): answered quietly
        assert "plan request rejected: " + response.message in planner.output()


@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("module_size", -0.4, "module_size"),
        ("lambda1", 2.0e6, "lambda1"),
        ("time_limit", -1.0, "time_limit"),
        ("seed", -2, "seed"),
        ("method", "annealing", "unknown method 'annealing'"),
        ("marker_frame", "map", "read-only"),
        ("structure_file", "/nonexistent/structure.json", "is not inside an allowed directory"),
        ("structure_dirs", ["/"], "read-only"),
    ],
)
def test_parameter_out_of_range_is_rejected_with_a_reason(ros, planner, name, value, reason):
    before = get_parameters(ros, name)
    result = set_parameter(ros, name, value)
    assert not result.successful
    assert reason in result.reason
    assert get_parameters(ros, name) == before


def test_lambda3_request_field_and_parameter(ros, planner):
    """Issue 10: the hover-energy weight; a request's negative lambda3 (the message default)
    means the node's parameter (0 = the paper's fitness), >= 0 overrides it.
    """
    default = call_plan(ros, plan_request(method="default", seed=5))
    assert default.success, default.message
    assert PlanStructure.Request().lambda3 < 0
    paper = plan(SIX, PlannerSettings(method="default", seed=5))
    assert default.structure.fitness == pytest.approx(paper.fitness, rel=1e-12)
    request = plan_request(method="default", seed=5)
    request.lambda3 = 0.02
    weighted = call_plan(ros, request)
    assert weighted.success, weighted.message
    core = plan(SIX, PlannerSettings(method="default", seed=5, lambda3=0.02))
    assert weighted.structure.fitness == pytest.approx(core.fitness, rel=1e-12)
    aim = np.asarray(weighted.structure.aim).reshape(6, 4)
    structure = FlightStructure.from_aim(SIX, aim, 0.4)
    hover = structure_fitness(structure).hover_thrusts
    expected = structure_fitness(structure).fitness - 0.02 * float(hover @ hover)
    assert weighted.structure.fitness == pytest.approx(expected, rel=1e-12)
    assert set_parameter(ros, "lambda3", 0.02).successful
    try:
        by_parameter = call_plan(ros, plan_request(method="default", seed=5))
        assert by_parameter.structure.fitness == pytest.approx(core.fitness, rel=1e-12)
        assert not set_parameter(ros, "lambda3", -1.0).successful
    finally:
        assert set_parameter(ros, "lambda3", 0.0).successful


def test_lambdas_cannot_both_be_zero(ros, planner):
    assert set_parameter(ros, "lambda1", 0.0).successful
    try:
        result = set_parameter(ros, "lambda2", 0.0)
        assert not result.successful and "both be 0" in result.reason
    finally:
        assert set_parameter(ros, "lambda1", 1.0).successful
    assert get_parameters(ros, "lambda1", "lambda2") == [1.0, 1.0]


def test_parameters_answer_while_a_long_plan_runs_and_a_second_plan_is_refused(ros, planner):
    """Checked by order, not by wall time: the long plan (an action goal that only a cancel or
    its 30 s limit ends) has run a generation before the parameter request, and the refusal of
    the second plan, sent after the parameters answered, is the node saying it still runs.
    """
    assert ros.action_client.wait_for_server(timeout_sec=TIMEOUT)
    feedback = []
    goal = PlanStructureAction.Goal(
        modules=modules_to_msgs(LARGE), method="ga1", seed=2, time_limit=30.0
    )
    handle = ros.result(
        ros.action_client.send_goal_async(goal, feedback_callback=feedback.append), TIMEOUT
    )
    assert handle.accepted
    long_plan = handle.get_result_async()
    assert ros.spin_until(lambda: feedback, TIMEOUT), planner.output()
    assert get_parameters(ros, "method", "module_size") == ["default", 0.4]
    second = call_plan(ros, plan_request(seed=3))
    assert not second.success and "a plan is already running" in second.message
    ros.result(handle.cancel_goal_async(), TIMEOUT)
    answer = ros.result(long_plan, TIMEOUT)
    assert answer.status == GoalStatus.STATUS_CANCELED, "the long plan ended before the checks"
    # The service's time limit: GA1 on 100 modules needs far more than 1 s of generations.
    response = call_plan(ros, plan_request(modules=LARGE, method="ga1", seed=2, time_limit=1.0))
    assert response.success, response.message
    assert response.stopped_by in ("time_limit", "max_generations", "converged")
    if response.stopped_by == "time_limit":
        assert response.planning_time >= 1.0


def test_action_gives_feedback_and_the_result(ros, planner):
    assert ros.action_client.wait_for_server(timeout_sec=TIMEOUT)
    feedback = []
    goal = PlanStructureAction.Goal(
        modules=modules_to_msgs(LARGE), method="ga1", seed=4, time_limit=1.5
    )
    handle = ros.result(
        ros.action_client.send_goal_async(
            goal, feedback_callback=lambda f: feedback.append(f.feedback)
        ),
        TIMEOUT,
    )
    assert handle.accepted
    answer = ros.result(handle.get_result_async(), TIMEOUT)
    assert answer.status == GoalStatus.STATUS_SUCCEEDED
    result = answer.result
    assert result.success, result.message
    assert len(feedback) >= 3
    generations = [f.generation for f in feedback]
    best = [f.best_fitness for f in feedback]
    evaluations = [f.evaluations for f in feedback]
    assert generations == sorted(generations) and evaluations == sorted(evaluations)
    assert all(
        b2 >= b1 for b1, b2 in zip(best, best[1:], strict=False)
    )  # elitist GA: the best never falls
    assert best[-1] <= result.structure.fitness * (1 - 1e-9) or best[-1] == pytest.approx(
        result.structure.fitness
    )
    assert result.best_fitness_per_generation[generations[-1]] == pytest.approx(best[-1], rel=1e-9)


def test_exact_method_feedback_carries_the_bound_and_the_answer_the_gap(ros, planner):
    """Issue 17: the exact method's action feedback has upper_bound and gap; its answer reports
    the certified gap (0 once complete); a heuristic's answer has NaN there.
    """
    assert ros.action_client.wait_for_server(timeout_sec=TIMEOUT)
    feedback = []
    nine = random_inventory(9, np.random.default_rng(12), 0.4)
    goal = PlanStructureAction.Goal(modules=modules_to_msgs(nine), method="exact", seed=2)
    handle = ros.result(
        ros.action_client.send_goal_async(
            goal, feedback_callback=lambda f: feedback.append(f.feedback)
        ),
        TIMEOUT,
    )
    assert handle.accepted
    answer = ros.result(handle.get_result_async(), 60.0)
    result = answer.result
    assert result.success, result.message
    assert result.stopped_by == "complete" and result.gap == 0.0
    assert result.upper_bound == pytest.approx(result.structure.fitness, rel=1e-12)
    core = plan(nine, PlannerSettings(method="exact", seed=2))
    assert result.structure.fitness == pytest.approx(core.fitness, rel=1e-12)
    assert feedback, "the exact method reports its progress"
    for f in feedback:
        assert f.upper_bound >= f.best_fitness - 1e-9 * abs(f.best_fitness)
        assert f.gap >= 0.0 or math.isinf(f.gap)
    heuristic = call_plan(ros, plan_request(seed=3))
    assert heuristic.success and math.isnan(heuristic.upper_bound) and math.isnan(heuristic.gap)


def test_a_200_module_replan_keeps_its_time_limit_over_the_service(ros, planner):
    """Issue 17, item 2: a 200-module re-plan keeps a 2 s limit over the service.

    It used to take 31-137 s (the from-scratch optimizer ran unbounded) and returned only K = 0,
    refusing every other plan meanwhile. Now it answers as cut short by its limit, with a front
    of several points and its docking sequence, and the node takes the next plan at once. (The
    CPU time against the limit is measured by ``benchmarks/bench_reconfigure.py
    --service-limit``, not here.)
    """
    first = call_plan(ros, plan_request(modules=LARGE, seed=3, time_limit=2.0), timeout=60.0)
    assert first.success, first.message
    fewer = [m for k, m in enumerate(LARGE) if k not in (7, 99)]
    fewer += list(random_inventory(1, np.random.default_rng(9), 0.4, prefix="new"))
    # a re-plan's one method is reconfigure (issue 16 item 2: "" or "reconfigure")
    request = plan_request(modules=fewer, method="", seed=3, time_limit=2.0)
    request.source = PlanStructure.Request.SOURCE_GIVEN
    request.current_structure = first.structure
    request.max_moves = -1
    request.pareto = True
    replan = call_plan(ros, request, timeout=60.0)
    assert replan.success, replan.message
    assert replan.stopped_by == "time_limit"
    assert len(replan.pareto_front) >= 2 and replan.docking_sequence
    assert [s.module_id for s in replan.docking_sequence if s.kind == "dock"] == [fewer[-1].id]
    after = call_plan(ros, plan_request(seed=4))
    assert after.success, after.message


def test_action_cancel_returns_the_best_so_far(ros, planner):
    assert ros.action_client.wait_for_server(timeout_sec=TIMEOUT)
    feedback = []
    goal = PlanStructureAction.Goal(
        modules=modules_to_msgs(LARGE), method="ga1", seed=6, time_limit=30.0
    )
    handle = ros.result(
        ros.action_client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f)),
        TIMEOUT,
    )
    assert ros.spin_until(lambda: feedback, TIMEOUT)
    ros.result(handle.cancel_goal_async(), TIMEOUT)
    answer = ros.result(handle.get_result_async(), TIMEOUT)
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert not answer.result.success and "cancelled" in answer.result.message
    structure = structure_from_msg(answer.result.structure)  # the best so far is a valid layout
    assert structure.n == MAX_MODULES
    assert call_plan(ros, plan_request(seed=3)).success


def test_structure_file_parameter_and_service_publish_a_saved_layout(ros, planner, structure_dir):
    tmp_path = structure_dir
    saved = plan(load_inventory("five_equal"), PlannerSettings(method="exhaustive", seed=0))
    path = save_result(saved, tmp_path / "five.yaml")
    structures = []
    sub = ros.node.create_subscription(
        FlightStructureMsg, "/flight_structure", structures.append, LATCHED_QOS
    )
    try:
        assert ros.spin_until(lambda: structures, TIMEOUT)  # the current (latched) one
        previous_id = structures[-1].structure_id
        assert set_parameter(ros, "structure_file", str(path)).successful
        assert ros.spin_until(lambda: structures[-1].structure_id != previous_id, TIMEOUT)
        msg = structures[-1]
        expected, _ = load_structure_file(path)
        assert structure_from_msg(msg).aim.tolist() == expected.aim.tolist()
        assert (
            msg.fitness == pytest.approx(saved.fitness, rel=1e-12) and msg.method == "exhaustive"
        )
        trigger = ros.node.create_client(Trigger, "/planner_node/publish_structure_file")
        answer = ros.call(trigger, Trigger.Request(), TIMEOUT)
        assert answer.success, answer.message
        assert ros.spin_until(lambda: structures[-1].structure_id != msg.structure_id, TIMEOUT)
    finally:
        ros.node.destroy_subscription(sub)
        set_parameter(ros, "structure_file", "")
    (tmp_path / "broken.yaml").write_text("modules: []\naim: []\nmodule_size: 0.4\n")
    result = set_parameter(ros, "structure_file", str(tmp_path / "broken.yaml"))
    assert not result.successful and "broken.yaml" in result.reason


def test_modquad_plan_service_client(ros, planner, ros_env, tmp_path):
    output = tmp_path / "planned.json"
    base = [
        str(find_executable("modquad_opt", "modquad-plan")),
        "--service",
        "five_equal",
        "--seed",
        "4",
        "--quiet",
    ]
    command = base + ["--timeout", str(TIMEOUT), "--output", str(output)]
    done = subprocess.run(
        command, env=ros_env, capture_output=True, text=True, timeout=2 * TIMEOUT
    )
    assert done.returncode == 0, done.stderr
    core = plan(load_inventory("five_equal"), PlannerSettings(method="default", seed=4))
    structure, document = load_structure_file(output)
    assert document["fitness"] == pytest.approx(core.fitness, rel=1e-12)
    assert structure.aim.tolist() == core.structure.aim.tolist()
    assert f"fitness {core.fitness:.6g}" in done.stdout
    # A service that does not exist: a clear error within the timeout, exit status 1.
    missing = subprocess.run(
        base + ["--service-name", "/no_such_planner", "--timeout", "1.5"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert (
        missing.returncode == 1
        and "/no_such_planner is not available after 1.5 s" in missing.stderr
    )


def _fill(message, fields):
    """Set message fields from a YAML mapping, as `ros2 service call` does."""
    for name, value in fields.items():
        current = getattr(message, name)
        if isinstance(value, dict):
            _fill(current, value)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            item_type = (
                type(message)
                .SLOT_TYPES[list(message.get_fields_and_field_types()).index(name)]
                .value_type
            )
            module = __import__(".".join(item_type.namespaces), fromlist=[item_type.name])
            items = []
            for entry in value:
                item = getattr(module, item_type.name)()
                _fill(item, entry)
                items.append(item)
            setattr(message, name, items)
        else:
            setattr(message, name, type(current)(value))


def test_readme_service_call_example_is_a_valid_request(ros, planner):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    marker = 'ros2 service call /plan_structure modquad_msgs/srv/PlanStructure "'
    start = readme.index(marker) + len(marker)
    request = PlanStructure.Request()
    _fill(request, yaml.safe_load(readme[start : readme.index('"\n```', start)]))
    assert len(request.modules) == 5 and request.seed == 7
    response = call_plan(ros, request)
    assert response.success, response.message
    assert response.structure.over_actuated and len(response.structure.aim) == 20
