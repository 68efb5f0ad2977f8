"""The service entry points that came with faults and re-planning hold against careless and
hostile requests (issue 16 items 1, 2, 5, 10), over DDS against the installed nodes.

* item 1: a re-plan's ``current_structure.module_size`` outside [MIN_MODULE_SIZE,
  MAX_MODULE_SIZE] is refused naming module_size (before any planning), the ends are accepted;
* item 2: a re-plan honours or refuses ``lambda3`` and ``method``, and a successful one says what
  it used;
* item 5: ``~/inject_fault`` quotes at most a bounded part of what it is sent (reply and log),
  and accepts ``at_time = MAX_FAULT_TIME``, the documented maximum;
* item 10: an empty request is a probe, answered at once even while a plan runs, so a client can
  make sure answers reach it (``service_client.wait_for_response_path``) before it plans.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Point  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sim_helpers import spin_until, start_simulator, structure_msg  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from modquad_common.inventory import MAX_MODULES  # noqa: E402
from modquad_common.limits import (  # noqa: E402
    MAX_LAMBDA,
    MAX_MODULE_ID_LENGTH,
    MAX_MODULE_SIZE,
    MAX_QUOTED_CHARS,
    MIN_MODULE_SIZE,
)
from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_common.ros.qos import LATCHED_QOS, PLAN_SERVICE_QOS  # noqa: E402
from modquad_common.ros.service_client import wait_for_response_path  # noqa: E402
from modquad_common.ros.structure_msgs import (  # noqa: E402
    modules_to_msgs,
    structure_from_msg,
    StructureMessageError,
)
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.srv import InjectFault, PlanStructure  # noqa: E402
from modquad_opt.planner import plan, PlannerSettings  # noqa: E402
from modquad_opt.replan_settings import REPLAN_METHOD  # noqa: E402
from modquad_opt.ros.conversions import structure_to_msg  # noqa: E402
from modquad_opt.ros.planner_node import PROBE_MESSAGE  # noqa: E402
from modquad_sim.faults import MAX_FAULT_TIME  # noqa: E402

TIMEOUT = 30.0
SIX = random_inventory(6, np.random.default_rng(3), 0.4)
PLAN = plan(SIX, PlannerSettings(seed=3))
LARGE = random_inventory(MAX_MODULES, np.random.default_rng(1), 0.4)
#: The longest reply an echo may make: a message of fixed words around a few quoted values.
REPLY_BOUND = 8 * MAX_QUOTED_CHARS + 400
SERVICE = "/plan_limits"


def current_msg(module_size: float | None = None) -> FlightStructureMsg:
    """The six-module plan as a FlightStructure message, scaled to ``module_size``."""
    msg = structure_to_msg(PLAN, rclpy.clock.Clock().now().to_msg(), "limits-current")
    if module_size is not None:
        scale = module_size / PLAN.structure.module_size
        msg.module_size = float(module_size)
        msg.positions = [Point(x=p.x * scale, y=p.y * scale, z=p.z * scale) for p in msg.positions]
    return msg


def replan_request(**fields) -> PlanStructure.Request:
    request = PlanStructure.Request(
        modules=modules_to_msgs(SIX),
        seed=1,
        time_limit=20.0,
        source=PlanStructure.Request.SOURCE_GIVEN,
        current_structure=current_msg(),
        max_moves=-1,
    )
    for name, value in fields.items():
        setattr(request, name, value)
    return request


@pytest.fixture(scope="module")
def planner(start_executable_module, ros):
    process = start_executable_module(
        "modquad_opt",
        "planner_node",
        "--ros-args",
        "-r",
        "__node:=planner_limits",
        "-r",
        f"/plan_structure:={SERVICE}",
        "-r",
        "/flight_structure:=/flight_structure_limits",
        "-r",
        "/structure_markers:=/structure_markers_limits",
    )
    client = ros.node.create_client(PlanStructure, SERVICE, qos_profile=PLAN_SERVICE_QOS)
    if not client.wait_for_service(timeout_sec=TIMEOUT):
        pytest.fail(f"{SERVICE} did not appear:\n{process.output()}")
    assert wait_for_response_path(client, PlanStructure.Request(), ros.executor, _deadline())
    ros.limits_client = client
    ros.limits_parameters = ros.node.create_client(SetParameters, "/planner_limits/set_parameters")
    yield process
    assert process.stop() == 0, process.output()
    assert "Traceback" not in process.output()


def _deadline() -> float:
    return time.monotonic() + TIMEOUT


def call(ros, request, timeout=TIMEOUT * 2):
    return ros.call(ros.limits_client, request, timeout)


# ------------------------------------------------------------------ item 1


@pytest.mark.parametrize(
    "size",
    [MIN_MODULE_SIZE / 10, MAX_MODULE_SIZE * 10, 1e-300, 5e-324, math.nan, math.inf, 0.0, -0.4],
)
def test_item1_structure_messages_refuse_a_module_size_out_of_range(size):
    with pytest.raises(StructureMessageError, match="module_size"):
        structure_from_msg(current_msg(size))


@pytest.mark.parametrize(
    "size, accepted",
    [
        (MIN_MODULE_SIZE, True),
        (MAX_MODULE_SIZE, True),
        (MIN_MODULE_SIZE / 10, False),
        (MAX_MODULE_SIZE * 10, False),
        (1e-300, False),
    ],
)
def test_item1_replan_module_size_is_checked_against_its_range(ros, planner, size, accepted):
    answer = call(ros, replan_request(current_structure=current_msg(size)))
    if accepted:
        assert answer.success, answer.message
        assert answer.structure.module_size == size
    else:
        assert not answer.success
        assert "current_structure: module_size must be in" in answer.message, answer.message


# ------------------------------------------------------------------ item 2


@pytest.mark.parametrize(
    "fields, named",
    [
        ({"lambda3": 5.0}, "lambda3"),
        ({"lambda3": 1e-3}, "lambda3"),
        ({"lambda3": math.nan}, "lambda3"),
        ({"lambda3": MAX_LAMBDA * 10}, "lambda3"),
        ({"method": "ga1"}, "method"),
        ({"method": "default"}, "method"),
        ({"method": "x" * 100_000}, "method"),
    ],
)
def test_item2_a_replan_refuses_what_it_cannot_honour(ros, planner, fields, named):
    for source in (
        PlanStructure.Request.SOURCE_GIVEN,
        PlanStructure.Request.SOURCE_LAST_PUBLISHED,
    ):
        answer = call(ros, replan_request(source=source, **fields))
        assert not answer.success and named in answer.message, answer.message
        assert len(answer.message) < REPLY_BOUND


def test_item2_a_replan_says_what_it_used(ros, planner):
    for method in ("", REPLAN_METHOD):
        answer = call(ros, replan_request(method=method, lambda3=0.0))
        assert answer.success, answer.message
        assert answer.structure.method == REPLAN_METHOD
        assert f"method {REPLAN_METHOD}" in answer.message and "lambda3 0" in answer.message


def test_item2_the_nodes_lambda3_parameter_is_not_dropped_either(ros, planner):
    def set_lambda3(value: float):
        value_msg = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request = SetParameters.Request(parameters=[Parameter(name="lambda3", value=value_msg)])
        assert ros.call(ros.limits_parameters, request, TIMEOUT).results[0].successful

    set_lambda3(2.0)
    try:
        answer = call(ros, replan_request(lambda3=-1.0))  # the node's: 2, not honoured
        assert not answer.success and "lambda3 parameter" in answer.message, answer.message
        scratch = call(ros, PlanStructure.Request(modules=modules_to_msgs(SIX), seed=1))
        assert scratch.success, scratch.message  # a plan from scratch honours it
    finally:
        set_lambda3(0.0)


# ------------------------------------------------------------------ item 10


def test_item10_an_empty_request_is_a_probe_answered_even_during_a_plan(ros, planner):
    long_plan = ros.limits_client.call_async(
        PlanStructure.Request(
            modules=modules_to_msgs(LARGE), method="ga1", seed=2, time_limit=20.0
        )
    )
    busy = call(ros, PlanStructure.Request(modules=modules_to_msgs(SIX), seed=1))
    probe = call(ros, PlanStructure.Request())
    assert not busy.success and "already running" in busy.message  # the long plan runs
    assert not probe.success and probe.message == PROBE_MESSAGE
    ros.result(long_plan, TIMEOUT * 3)


# ------------------------------------------------------------------ item 5


@pytest.fixture(scope="module")
def simulator(tmp_path_factory, ros):
    tmp_path = tmp_path_factory.mktemp("inject")
    sim = start_simulator(
        tmp_path, "inject_limits", time_mode="lockstep", initial_position=[0.0, 0.0, 2.0]
    )
    publisher = ros.node.create_publisher(FlightStructureMsg, "flight_structure", LATCHED_QOS)
    publisher.publish(structure_msg(PLAN.structure, "inject-limits"))
    inject = ros.node.create_client(InjectFault, "/simulator_node/inject_fault")
    reset = ros.node.create_client(Trigger, "/reset")
    assert inject.wait_for_service(timeout_sec=TIMEOUT), sim.log()
    assert spin_until(
        ros.executor,
        lambda: ros.call(reset, Trigger.Request(), TIMEOUT).success,
        TIMEOUT,
        step=0.2,
    ), sim.log()
    ros.inject, ros.reset = inject, reset
    yield sim
    ros.node.destroy_publisher(publisher)
    assert sim.stop() == 0, sim.log()


def inject(ros, **fields) -> InjectFault.Response:
    request = InjectFault.Request(
        module_id=PLAN.structure.modules[0].id, kind="dead", at_time=-1.0
    )
    for name, value in fields.items():
        setattr(request, name, value)
    answer = ros.call(ros.inject, request, TIMEOUT)
    ros.call(ros.reset, Trigger.Request(), TIMEOUT)  # every module repaired for the next case
    return answer


@pytest.mark.parametrize(
    "fields",
    [
        {"module_id": "x" * 1_000_000},
        {"module_id": "m" * (MAX_MODULE_ID_LENGTH + 1)},
        {"kind": "k" * 1_000_000},
        {"module_id": "\n" * 10_000},
    ],
)
def test_item5_inject_fault_echoes_a_bounded_part_of_what_it_gets(ros, simulator, fields):
    answer = inject(ros, **fields)
    assert not answer.success and len(answer.message) < REPLY_BOUND, len(answer.message)
    longest = max(len(line) for line in simulator.log().splitlines())
    assert longest < REPLY_BOUND


def test_item5_at_time_up_to_max_fault_time_is_accepted(ros, simulator):
    assert inject(ros, at_time=MAX_FAULT_TIME).success
    over = inject(ros, at_time=MAX_FAULT_TIME * (1 + 1e-9))
    assert not over.success and "MAX_FAULT_TIME" in over.message
    for bad in (math.nan, math.inf, -math.inf):
        assert not inject(ros, at_time=bad).success
    weak = inject(ros, kind="weak", factor=math.nan)
    assert not weak.success and "factor" in weak.message
