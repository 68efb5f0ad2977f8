"""planner_node under hostile and careless input (issue 7, planner side), over DDS.

One installed planner_node process serves the whole module: a hypothesis fuzz over
/plan_structure (every request answered or refused with a reason, no traceback, the node alive
and planning after), a burst of 50 clients at once (each answered or refused as busy), and the
regression cases of issue 7: -inf layouts never published, extreme magnitudes refused by the
named ranges, a YAML alias bomb as structure_file refused at once, structure_file confined to
structure_dirs, the exhaustive default time limit. Limits are referenced by their named
constants.
"""

from __future__ import annotations

import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Vector3  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from modquad_common import limits  # noqa: E402
from modquad_common.bounded_reader import MAX_DOCUMENT_NODES  # noqa: E402
from modquad_common.inventory import load_inventory, MAX_MODULES  # noqa: E402
from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_common.ros.qos import LATCHED_QOS, PLAN_SERVICE_QOS  # noqa: E402
from modquad_common.ros.structure_msgs import modules_to_msgs  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import Module as ModuleMsg  # noqa: E402
from modquad_msgs.srv import PlanStructure  # noqa: E402

TIMEOUT = 20.0  # s, for any single answer that should come at once
#: Requests sent by the service fuzz per run (the CLI fuzz adds its own).
FUZZ_REQUESTS = 150
#: Clients calling at the same instant in the burst test (issue 7: 20 lost half their requests).
BURST_CLIENTS = 50
#: Exhaustive limit the node runs with here, s: bounds the exhaustive requests of the fuzz.
EXHAUSTIVE_LIMIT = 0.5
FIVE = random_inventory(5, np.random.default_rng(3), 0.4)
INERTIA_RANGE = (
    f"inertia[0] must be in [{limits.MIN_MODULE_INERTIA:g}, {limits.MAX_MODULE_INERTIA:g}] kg m^2"
)


def module_msg(name="m", mass=2.0, inertia=(0.05, 0.05, 0.03), max_thrust=60.0) -> ModuleMsg:
    return ModuleMsg(
        id=name,
        mass=mass,
        inertia=Vector3(x=inertia[0], y=inertia[1], z=inertia[2]),
        max_thrust=max_thrust,
    )


def request(modules=FIVE, method="default", seed=1, time_limit=0.0) -> PlanStructure.Request:
    msgs = (
        list(modules)
        if modules and isinstance(modules[0], ModuleMsg)
        else modules_to_msgs(modules)
    )
    return PlanStructure.Request(modules=msgs, method=method, seed=seed, time_limit=time_limit)


@pytest.fixture(scope="module")
def allowed_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("allowed")


@pytest.fixture(scope="module")
def node(start_executable_module, ros, allowed_dir):
    process = start_executable_module(
        "modquad_opt",
        "planner_node",
        "--ros-args",
        "-r",
        "__node:=planner_robustness",
        "-r",
        "/plan_structure:=/plan_robust",
        "-r",
        "/flight_structure:=/flight_robust",
        "-r",
        "/structure_markers:=/markers_robust",
        "-p",
        f"structure_dirs:=['{allowed_dir}']",
        "-p",
        f"exhaustive_time_limit:={EXHAUSTIVE_LIMIT}",
    )
    ros.robust_client = ros.node.create_client(PlanStructure, "/plan_robust")
    ros.robust_params = ros.node.create_client(SetParameters, "/planner_robustness/set_parameters")
    if not ros.robust_client.wait_for_service(timeout_sec=TIMEOUT):
        pytest.fail(f"/plan_robust did not appear within {TIMEOUT} s:\n{process.output()}")
    yield process
    assert process.stop() == 0, process.output()
    assert "Traceback" not in process.output(), process.output()


def call(ros, req, timeout=TIMEOUT):
    return ros.call(ros.robust_client, req, timeout)


def set_parameter(ros, name, value):
    if isinstance(value, str):
        parameter_value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        parameter_value = ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)
        )
    req = SetParameters.Request(parameters=[Parameter(name=name, value=parameter_value)])
    return ros.call(ros.robust_params, req, TIMEOUT).results[0]


def assert_alive_and_planning(ros, node):
    assert node.popen.poll() is None, node.output()
    assert "Traceback" not in node.output()
    answer = call(ros, request(seed=2))
    assert answer.success, answer.message


def latched_structures(ros):
    """A list that receives every /flight_robust message (the latched one first), and the sub."""
    received = []
    sub = ros.node.create_subscription(
        FlightStructureMsg, "/flight_robust", received.append, LATCHED_QOS
    )
    return received, sub


# ---------------------------------------------------------------- the fuzz

MAGNITUDES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(
        [0.0, -1.0, 5e-324, 1e-200, 1e100, 1e200, 1e308, math.nan, math.inf, -math.inf]
    ),
    st.floats(min_value=limits.MIN_MODULE_MASS, max_value=10.0),
)
PLAUSIBLE_MODULE = st.builds(
    lambda mass, j, thrust: (mass, (j, j, 0.7 * j), thrust),
    st.floats(min_value=0.5, max_value=5.5),
    st.floats(min_value=0.01, max_value=0.2),
    st.floats(min_value=20.0, max_value=200.0),
)
ANY_MODULE = st.tuples(MAGNITUDES, st.tuples(MAGNITUDES, MAGNITUDES, MAGNITUDES), MAGNITUDES)
IDS = st.one_of(st.none(), st.text(max_size=8), st.just("x" * 200), st.just(""), st.just(" "))


@st.composite
def fuzz_requests(draw) -> PlanStructure.Request:
    count = draw(st.one_of(st.integers(0, 7), st.sampled_from([MAX_MODULES + 1])))
    kind = PLAUSIBLE_MODULE if count > 7 or draw(st.booleans()) else ANY_MODULE
    modules = []
    for index in range(count):
        mass, inertia, thrust = draw(kind)
        name = draw(IDS)
        modules.append(module_msg(f"m{index}" if name is None else name, mass, inertia, thrust))
    method = draw(
        st.sampled_from(["", "default", "exhaustive", "ga1", "ga2", "annealing", "x" * 300])
    )
    if method.startswith("ga"):
        # A GA plan without a short limit runs for seconds: fuzz its budget near one generation.
        time_limit = draw(
            st.one_of(st.floats(1e-9, 0.05), st.sampled_from([math.nan, math.inf, 1e300, -1e300]))
        )
    else:
        time_limit = draw(
            st.one_of(
                st.just(0.0),
                st.floats(-10.0, 5.0),
                st.floats(allow_nan=True),
                st.sampled_from([limits.MAX_TIME_LIMIT * 2, 5e-324]),
            )
        )
    seed = draw(st.integers(-(2**63), 2**63 - 1))
    return PlanStructure.Request(modules=modules, method=method, seed=seed, time_limit=time_limit)


def test_fuzzed_service_requests_are_answered_or_refused_and_the_node_survives(ros, node):
    answered = []

    @settings(
        max_examples=FUZZ_REQUESTS,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
    @given(fuzz_requests())
    def one_request(req):
        response = call(ros, req)
        answered.append(response.success)
        if response.success:
            msg = response.structure
            assert msg.over_actuated and math.isfinite(msg.fitness), response
            assert len(msg.aim) == 4 * len(req.modules)
        else:
            assert response.message and "internal error" not in response.message, response.message
            assert len(response.message) < 1000

    one_request()
    assert len(answered) >= FUZZ_REQUESTS
    assert_alive_and_planning(ros, node)


# ---------------------------------------------------------------- burst (item 4)


def test_a_burst_of_clients_is_answered_or_refused_as_busy(ros, node):
    # Every client's response reader receives every response of the burst (Fast DDS filters
    # them by client after delivery), so clients need the deep queue too.
    clients = [
        ros.node.create_client(PlanStructure, "/plan_robust", qos_profile=PLAN_SERVICE_QOS)
        for _ in range(BURST_CLIENTS)
    ]
    try:
        assert all(c.wait_for_service(timeout_sec=TIMEOUT) for c in clients)
        # A plan that keeps the node busy while the burst arrives.
        futures = [c.call_async(request(seed=k)) for k, c in enumerate(clients)]
        assert ros.spin_until(lambda: all(f.done() for f in futures), 3 * TIMEOUT), (
            f"{sum(not f.done() for f in futures)} of {BURST_CLIENTS} requests never answered"
        )
    finally:
        for client in clients:
            ros.node.destroy_client(client)
    answers = [f.result() for f in futures]
    planned = [a for a in answers if a.success]
    busy = [a for a in answers if not a.success]
    assert planned, "no request of the burst was planned"
    assert all("a plan is already running" in a.message for a in busy), {a.message for a in busy}
    assert_alive_and_planning(ros, node)


# ---------------------------------------------------------------- regression cases


@pytest.mark.parametrize("seed", [2, 5, 33])
def test_first_three_case1_modules_plan_over_the_service(ros, node, seed):
    # Issue 7 item 2: these seeds answered "internal error" (disconnected restart layouts).
    answer = call(ros, request(modules=load_inventory("case1")[:3], seed=seed))
    assert answer.success, answer.message
    assert answer.structure.over_actuated and math.isfinite(answer.structure.fitness)


@pytest.mark.parametrize("method", ["ga1", "ga2"])
def test_ga_without_a_layout_in_its_budget_fails_and_publishes_nothing(ros, node, method):
    assert call(ros, request(seed=4)).success  # something latched to compare with
    received, sub = latched_structures(ros)
    try:
        assert ros.spin_until(lambda: received, TIMEOUT)
        latched_id = received[-1].structure_id
        answer = call(ros, request(method=method, seed=1, time_limit=1e-9))
        assert not answer.success and "no over-actuated layout" in answer.message
        assert answer.stopped_by == "time_limit"
    finally:
        ros.node.destroy_subscription(sub)
    # Nothing new was published: a fresh subscriber still gets the previous layout.
    again, sub = latched_structures(ros)
    try:
        assert ros.spin_until(lambda: again, TIMEOUT)
        assert again[-1].structure_id == latched_id
    finally:
        ros.node.destroy_subscription(sub)


@pytest.mark.parametrize(
    "modules, reason",
    [
        (
            [module_msg(f"m{k}", inertia=(1e100,) * 3) for k in range(5)],
            INERTIA_RANGE,
        ),
        (
            [module_msg(f"m{k}", inertia=(1e308,) * 3) for k in range(5)],
            INERTIA_RANGE,
        ),
        ([module_msg(f"m{k}", 5e-324, (5e-324,) * 3, 5e-324) for k in range(5)], "must be in ["),
        (
            [module_msg(f"m{k}", mass=1e308) for k in range(5)],
            f"mass must be in [{limits.MIN_MODULE_MASS:g}, {limits.MAX_MODULE_MASS:g}] kg",
        ),
        (
            # 0 N is a passive module (issue 11); below it the named range refuses
            [module_msg(f"m{k}", max_thrust=-1.0) for k in range(5)],
            f"max_thrust must be in [{limits.MIN_MAX_THRUST:g}, {limits.MAX_MAX_THRUST:g}] N",
        ),
        (
            [module_msg(f"m{k}", max_thrust=0.0) for k in range(5)],
            "0 actuated module(s)",
        ),
        (
            [module_msg("x" * 100_000)] + [module_msg(f"m{k}") for k in range(4)],
            f"longer than {limits.MAX_MODULE_ID_LENGTH} characters",
        ),
    ],
)
def test_extreme_magnitudes_are_refused_by_the_named_ranges(ros, node, modules, reason):
    for method in ("default", "ga2"):
        answer = call(ros, request(modules=modules, method=method))
        assert not answer.success and reason in answer.message, answer.message
        assert len(answer.message) < 400
    assert_alive_and_planning(ros, node)


def test_alias_bomb_structure_file_is_refused_at_once(ros, node, allowed_dir):
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 10)]
    bomb = allowed_dir / "bomb.yaml"
    bomb.write_text(
        "\n".join(lines)
        + "\nmodules:\n  - {id: *a9, mass: 1, inertia: [1, 1, 1], max_thrust: 9}\n"
        "aim: [[0, 0, 0, 0]]\nmodule_size: 0.4\n"
    )
    assert bomb.stat().st_size < 1024
    result = set_parameter(ros, "structure_file", str(bomb))
    assert not result.successful and f"more than {MAX_DOCUMENT_NODES} nodes" in result.reason
    assert len(result.reason) < 400
    assert_alive_and_planning(ros, node)


def test_structure_file_outside_the_allowed_directories_is_refused_alike(ros, node, tmp_path):
    existing = tmp_path / "secret.json"
    existing.write_text("{}")
    reasons = []
    for path in (existing, tmp_path / "missing.json", "/etc/passwd.yaml"):
        result = set_parameter(ros, "structure_file", str(path))
        assert not result.successful
        reasons.append(result.reason.split(" is not inside ")[1])
    assert len(set(reasons)) == 1, reasons  # nothing tells whether a path outside exists


def test_exhaustive_without_a_time_limit_gets_the_service_default(ros, node):
    nine = random_inventory(9, np.random.default_rng(5), 0.4)  # one to two minutes if unbounded
    answer = call(
        ros,
        request(modules=nine, method="exhaustive", time_limit=0.0),
        timeout=TIMEOUT + EXHAUSTIVE_LIMIT,
    )
    assert answer.success, answer.message
    assert answer.stopped_by == "time_limit"
    assert answer.planning_time >= EXHAUSTIVE_LIMIT
