"""Plan through a running planner_node over ROS 2 (``modquad-plan --service``), without the
ros2 CLI.

The request carries the modules and the method, seed and time limit of the settings (seed None
-> -1 = the node's seed parameter; time_limit 0 = no limit). The node plans with its own
module_size, lambda1, lambda2 and hover_constraint parameters; the answer is checked against the
requested module size and fitness weights, so a mismatch is an error instead of a silently
different result (hover_constraint cannot be checked from the answer). Before the request, the
client waits for the answer to an empty probe request (re-sent every second): with rmw_fastrtps
an answer to a client the node has not fully discovered yet is dropped
(:mod:`modquad_common.ros.service_client`).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
import os
import time
from typing import Any

from modquad_common.errors import ModquadError
from modquad_common.inventory import Module, validate_modules
from modquad_common.limits import quote
from modquad_opt.model.fitness import structure_fitness
from modquad_opt.planner import PlannerSettings, PlanResult

#: Relative agreement required between the node's fitness and the one of the requested weights.
FITNESS_RTOL = 1e-9


class PlanServiceError(ModquadError):
    """The planner service is unreachable, did not answer in time, or refused the request."""


def _wait(executor: Any, future: Any, deadline: float) -> bool:
    while not future.done():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return False
        executor.spin_once(timeout_sec=min(remaining, 0.1))
    return True


def plan_via_service(
    modules: Sequence[Module],
    settings: PlannerSettings,
    service_name: str = "/plan_structure",
    timeout: float = 120.0,
) -> PlanResult:
    """Send a PlanStructure request to ``service_name`` and return its answer as a PlanResult.

    ``timeout`` (s) bounds the wait for the service to appear plus the wait for the answer.
    Raises :class:`PlanServiceError` when the service is not available within the timeout, when
    no answer arrives in time, when the node answers success = false (with its message), or when
    the node planned with another module size / other fitness weights than ``settings``; and the
    core's errors for invalid modules or settings (checked before anything is sent).
    """
    try:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from modquad_common.ros.qos import PLAN_SERVICE_QOS
        from modquad_common.ros.service_client import wait_for_response_path
        from modquad_common.ros.structure_msgs import modules_to_msgs
        from modquad_msgs.srv import PlanStructure

        from .conversions import plan_result_from_reply
    except ImportError as error:
        raise PlanServiceError(
            f"planning through the service needs ROS 2 (rclpy) and modquad_msgs: {error}; "
            "run bash ros2_ws/bootstrap.sh and source ros2_ws/env.sh"
        ) from None

    modules = validate_modules(modules)
    settings = settings.validated()
    if not (math.isfinite(timeout) and timeout > 0):
        raise PlanServiceError(f"timeout must be a finite time > 0 s, got {timeout}")
    deadline = time.monotonic() + timeout
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f"modquad_plan_client_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        try:
            # The node's deep queue: every client receives every response of a burst.
            client = node.create_client(PlanStructure, service_name, qos_profile=PLAN_SERVICE_QOS)
        except Exception as error:  # rclpy's InvalidServiceNameException and kin
            raise PlanServiceError(
                f"invalid service name {quote(service_name)}: {type(error).__name__}"
            ) from None
        if not client.wait_for_service(timeout_sec=timeout):
            raise PlanServiceError(
                f"service {service_name} is not available after {timeout:g} s: is planner_node "
                "running "
                f"(same ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, "
                "ROS_AUTOMATIC_DISCOVERY_RANGE="
                f"{os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'unset')})?"
            )
        # The node may not have matched this client's response reader yet (rmw_fastrtps then
        # drops the answer): get one answer to an empty request first (service_client).
        if not wait_for_response_path(client, PlanStructure.Request(), executor, deadline):
            raise PlanServiceError(
                f"{service_name} answered no probe request within {timeout:g} s"
            )
        request = PlanStructure.Request(
            modules=modules_to_msgs(modules),
            method=settings.method,
            seed=-1 if settings.seed is None else int(settings.seed),
            time_limit=float(settings.time_limit),
            lambda3=float(settings.lambda3),
        )
        future = client.call_async(request)
        if not _wait(executor, future, deadline):
            raise PlanServiceError(f"no answer from {service_name} within {timeout:g} s")
        response = future.result()
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    if not response.success:
        raise PlanServiceError(f"{service_name} refused the plan: {response.message}")
    result = plan_result_from_reply(response, settings)
    if not math.isclose(result.structure.module_size, settings.module_size, rel_tol=1e-12):
        raise PlanServiceError(
            f"the node planned with module_size {result.structure.module_size} m, not the "
            "requested "
            f"{settings.module_size} m: set its module_size parameter, or plan without --service"
        )
    expected = structure_fitness(
        result.structure, settings.lambda1, settings.lambda2, settings.lambda3
    ).fitness
    if not (
        expected == result.fitness or math.isclose(expected, result.fitness, rel_tol=FITNESS_RTOL)
    ):
        raise PlanServiceError(
            f"the node's fitness {result.fitness:.9g} is not that of lambda1={settings.lambda1}, "
            f"lambda2={settings.lambda2} ({expected:.9g}): the node uses other weights; set its "
            "lambda1/"
            "lambda2 parameters, or plan without --service"
        )
    return result
