"""planner_node: plans flight structures on request and publishes the current one.

Interfaces (default names, all remappable):

* service ``/plan_structure`` (modquad_msgs/srv/PlanStructure) and action ``/plan_structure``
  (modquad_msgs/action/PlanStructure, feedback: generation, best fitness, evaluations; a cancel
  stops the search and returns the best layout so far with success = false);
* publishes ``/flight_structure`` (modquad_msgs/msg/FlightStructure) and ``/structure_markers``
  (visualization_msgs/msg/MarkerArray), both reliable + transient local, depth 1, so a late
  subscriber receives the current layout;
* service ``~/publish_structure_file`` (std_srvs/srv/Trigger): re-read and publish the file named
  by the ``structure_file`` parameter.

Parameters (``config/planner.yaml``): method, seed, module_size, lambda1, lambda2, lambda3,
time_limit, exhaustive_time_limit (the limit of an exhaustive or exact plan that asks for
none),
hover_constraint, structure_file (confined to structure_dirs, read-only), marker_frame
(read-only). Changes are validated against the named ranges of :mod:`.limits`; a rejected change
leaves the old value and returns the reason.

The services use ``PLAN_SERVICE_QOS`` (depth 256): a burst of clients is queued, not dropped,
and every request is then planned or refused as busy within milliseconds. A plan that finds no
over-actuated layout in its budget answers success = false with the reason and publishes nothing.

One plan at a time: a plan request (service or action goal) that arrives while another plan
runs is refused at once with success = false and "a plan is already running ..." (not queued,
so a client never waits behind a search of unknown length). Plans run on executor threads of
their own callback group, so parameter, Trigger and other service calls are answered during a
plan. The node only converts messages and parameters and calls
:func:`modquad_opt.planner.plan`, or :func:`modquad_opt.reconfigure.replan.reconfigure` when a
request's ``source`` asks to re-plan from the given structure or the one it last published (the
answer then also holds the Pareto front and the docking sequence, and its message what the
re-plan used; a re-plan honours the time limit but not a cancel). A re-plan has one method
(``reconfigure``) and no hover-energy term: a request for another method or a lambda3 other than
0 is refused by name (:mod:`modquad_opt.replan_settings`), never silently dropped. A request
without modules is a probe, answered at once (also during a plan) and logged at debug level only:
clients send one before a plan request to be sure answers reach them
(:mod:`modquad_common.ros.service_client`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
import math
from pathlib import Path
import sys
import threading
import time
import uuid

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from modquad_common.bounded_reader import (
    allowed_directories,
    confine_path,
    display_path,
    PACKAGE_PREFIX,
)
from modquad_common.errors import ModquadError, StructureError
from modquad_common.limits import MAX_LAMBDA, MAX_MODULE_SIZE, MAX_TIME_LIMIT, MIN_MODULE_SIZE
from modquad_common.module_model import DEFAULT_MODULE_SIZE
from modquad_common.ros.callback_guard import GuardedNode, short_reason
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.parameters import describe, range_violation
from modquad_common.ros.qos import LATCHED_QOS, PLAN_SERVICE_QOS
from modquad_common.ros.structure_msgs import modules_from_msgs, structure_from_msg
from modquad_common.share import package_share_dir
from modquad_common.structure import FlightStructure
from modquad_msgs.action import PlanStructure as PlanStructureAction
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.srv import PlanStructure
from modquad_opt.errors import NoOverActuatedLayoutError, SettingsError
from modquad_opt.model.fitness import DEFAULT_LAMBDA1, DEFAULT_LAMBDA2, DEFAULT_LAMBDA3
from modquad_opt.planner import certified_gap, plan, PlannerSettings, SEED_BOUND
from modquad_opt.reconfigure.replan import reconfigure, ReconfigureSettings
from modquad_opt.reconfigure.report import plan_result
from modquad_opt.replan_settings import check_replan_lambda3, check_replan_method, replan_note
from modquad_opt.search.optimizer import Progress, StopReason
from modquad_opt.search.registry import check_method, METHODS
from modquad_opt.structure_file import load_structure_file, StructureFileError

from . import conversions

NODE_NAME = "planner_node"
#: Least time between two action feedback messages, s (GA generations can take ~1 ms).
FEEDBACK_PERIOD = 0.1
BUSY_MESSAGE = "a plan is already running; one plan at a time: retry when it has finished"
#: The answer to a request without modules, which clients send as a probe (it is answered at
#: once, also during a plan, so a client knows the answers reach it: service_client).
PROBE_MESSAGE = "no modules: nothing to plan (an empty request is a probe, answered at once)"
#: Default wall-time limit of an exhaustive or exact plan that asks for none, s (parameter
#: exhaustive_time_limit): an exhaustive plan of n = 10 distinct modules would hold the only
#: plan slot for about an hour, an exact one of n = 12 for about a minute.
EXHAUSTIVE_TIME_LIMIT = 60.0
#: Where structure_file may point (parameter structure_dirs): the package's share and the cwd.
DEFAULT_STRUCTURE_DIRS = [f"{PACKAGE_PREFIX}modquad_opt", "."]
#: The request sources of srv/PlanStructure (scratch, given, last published).
SOURCES = (
    PlanStructure.Request.SOURCE_SCRATCH,
    PlanStructure.Request.SOURCE_GIVEN,
    PlanStructure.Request.SOURCE_LAST_PUBLISHED,
)
#: Least time between two identical "busy" warnings in the log, s.
BUSY_LOG_PERIOD = 1.0


#: name -> (default, descriptor). Defaults equal config/planner.yaml.
PARAMETERS = {
    "method": (
        "default",
        describe(
            "Optimizer used when a request leaves method empty",
            constraints="one of " + ", ".join(METHODS),
        ),
    ),
    "seed": (
        -1,
        describe(
            "RNG seed used when a request's seed is negative; -1 = a fresh seed per plan "
            "(reported)",
            int_range=(-1, SEED_BOUND),
        ),
    ),
    "module_size": (
        DEFAULT_MODULE_SIZE,
        describe(
            "Side l of a module's square docking frame (distance between docked centres), m",
            float_range=(MIN_MODULE_SIZE, MAX_MODULE_SIZE),
        ),
    ),
    "lambda1": (
        DEFAULT_LAMBDA1,
        describe(
            "Fitness weight of cond(D_bar), dimensionless, >= 0 (not both lambdas 0)",
            float_range=(0.0, MAX_LAMBDA),
        ),
    ),
    "lambda2": (
        DEFAULT_LAMBDA2,
        describe(
            "Fitness weight of 1/sigma_min(D_bar)^2, dimensionless, >= 0 (not both lambdas 0)",
            float_range=(0.0, MAX_LAMBDA),
        ),
    ),
    "lambda3": (
        DEFAULT_LAMBDA3,
        describe(
            "Fitness weight of the minimum-norm hover thrust energy, 1/N^2, >= 0; 0 = the paper's "
            "fitness (used when a request's lambda3 is negative)",
            float_range=(0.0, MAX_LAMBDA),
        ),
    ),
    "time_limit": (
        0.0,
        describe(
            "Wall-time budget of a plan when a request's time_limit is negative, s; 0 = none",
            float_range=(0.0, MAX_TIME_LIMIT),
        ),
    ),
    "exhaustive_time_limit": (
        EXHAUSTIVE_TIME_LIMIT,
        describe(
            "Wall-time limit of an exhaustive or exact plan whose time limit (request or "
            "time_limit parameter) is 0 = none, s; 0 = such plans may run unbounded",
            float_range=(0.0, MAX_TIME_LIMIT),
        ),
    ),
    "hover_constraint": (
        True,
        describe(
            "default/exhaustive methods: accept only layouts whose minimum-norm hover thrusts "
            "stay within "
            "every module's max_thrust"
        ),
    ),
    "structure_file": (
        "",
        describe(
            "Saved structure file (.json/.yaml from modquad-plan --output) to publish at start or "
            "when set; "
            "'' = none. It must lie inside one of structure_dirs; a file that cannot be loaded is "
            "rejected with the reason"
        ),
    ),
    "structure_dirs": (
        list(DEFAULT_STRUCTURE_DIRS),
        describe(
            "Directories structure_file may point into (read-only: set at start). "
            f"'{PACKAGE_PREFIX}modquad_opt' = the package's share directory; other entries are "
            "paths, "
            "relative ones from the node's working directory ('.')",
            read_only=True,
        ),
    ),
    "marker_frame": (
        conversions.MARKER_FRAME,
        describe("Frame of the /structure_markers markers", read_only=True),
    ),
}


class PlannerNode(GuardedNode):
    """Thin ROS wrapper of :func:`modquad_opt.planner.plan` (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        # Fixed at start (read-only): a peer that may set parameters cannot widen it.
        self._structure_dirs = allowed_directories(
            list(self.get_parameter("structure_dirs").value),
            package_share_dir("modquad_opt", Path(__file__).resolve().parents[2]),
        )
        # Initial values (from a params file) get the same checks as later changes.
        initial = self._validate(
            {name: self.get_parameter(name).value for name in PARAMETERS}, load_file=True
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._plan_lock = threading.Lock()  # held while a plan runs
        self._publish_lock = threading.Lock()
        self._shutting_down = threading.Event()
        self._pending_file: tuple[FlightStructure, dict] | None = None
        self._last_published: FlightStructure | None = None  # SOURCE_LAST_PUBLISHED re-plans
        self._layouts = 0

        self._structure_pub = self.create_publisher(
            FlightStructureMsg, "flight_structure", LATCHED_QOS
        )
        self._marker_pub = self.create_publisher(MarkerArray, "structure_markers", LATCHED_QOS)
        planning = (
            ReentrantCallbackGroup()
        )  # several callbacks may enter; the lock admits one plan
        other = MutuallyExclusiveCallbackGroup()
        self.create_service(
            PlanStructure,
            "plan_structure",
            self._on_plan_service,
            qos_profile=PLAN_SERVICE_QOS,
            callback_group=planning,
        )
        self._action_server = ActionServer(
            self,
            PlanStructureAction,
            "plan_structure",
            execute_callback=self._execute_goal,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=planning,
            goal_service_qos_profile=PLAN_SERVICE_QOS,
            result_service_qos_profile=PLAN_SERVICE_QOS,
            cancel_service_qos_profile=PLAN_SERVICE_QOS,
        )
        self.create_service(
            Trigger, "~/publish_structure_file", self._on_publish_file, callback_group=other
        )

        if initial["structure_file"]:
            self._publish_file(*initial["structure_file_loaded"])
        self.get_logger().info(
            f"ready: /plan_structure (service + action), method {initial['method']}, "
            f"module_size {initial['module_size']} m"
        )

    # -------------------------------------------------------------- parameters

    def _validate(self, values: dict, load_file: bool) -> dict:
        """Check a full set of parameter values (raises ModquadError); with ``load_file`` also
        loads a non-empty structure_file (into ``structure_file_loaded``).
        """
        for name, value in values.items():  # every descriptor range, element-wise for arrays
            reason = range_violation(name, value, PARAMETERS[name][1])
            if reason is not None:
                raise SettingsError(reason)
        check_method(values["method"])
        self._settings_of(values).validated()  # the named ranges of .limits, NaN included
        checked = dict(values)
        if load_file and values["structure_file"]:
            checked["structure_file_loaded"] = self._load_structure_file(values["structure_file"])
        return checked

    def _load_structure_file(self, path: str) -> tuple[FlightStructure, dict]:
        """Load a structure file that lies inside the structure_dirs (else refused unopened)."""
        return load_structure_file(confine_path(path, self._structure_dirs, StructureFileError))

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        # Ranges and read-only were checked by rclpy against the descriptors before this call.
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values.update({p.name: p.value for p in parameters})
        changed_file = any(p.name == "structure_file" for p in parameters)
        try:
            checked = self._validate(values, load_file=changed_file)
        except ModquadError as error:
            self.get_logger().warning(f"parameter change rejected: {error}")
            return SetParametersResult(successful=False, reason=str(error))
        except Exception as error:  # noqa: BLE001 -- a change is refused, never a traceback
            reason = f"internal error: {short_reason(error)}"
            self.get_logger().error(f"parameter change rejected: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        self._pending_file = checked.get("structure_file_loaded")
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, _parameters) -> None:
        pending, self._pending_file = self._pending_file, None
        if pending is not None:
            self._publish_file(*pending)

    def _settings(self) -> PlannerSettings:
        """The node's default planner settings from its parameters."""
        return self._settings_of({name: self.get_parameter(name).value for name in PARAMETERS})

    @staticmethod
    def _settings_of(values: dict) -> PlannerSettings:
        seed = int(values["seed"])
        return PlannerSettings(
            method=values["method"],
            seed=None if seed < 0 else seed,
            module_size=float(values["module_size"]),
            lambda1=float(values["lambda1"]),
            lambda2=float(values["lambda2"]),
            lambda3=float(values["lambda3"]),
            time_limit=float(values["time_limit"]),
            hover_constraint=bool(values["hover_constraint"]),
        )

    def _request_settings(self, request, replan: bool = False) -> PlannerSettings:
        """Node settings with the request's overrides (sentinels of srv/PlanStructure). For a
        re-plan (``replan``) the method must be "" or "reconfigure" and lambda3 (the request's,
        else the node's parameter) 0: the re-planner has neither another method nor a
        hover-energy term, so asking for them is refused, never ignored.
        """
        settings = self._settings()
        if replan:
            check_replan_method(request.method, "method")
            if request.lambda3 < 0:  # the node's lambda3 parameter, which may not be 0
                check_replan_lambda3(settings.lambda3, "the node's lambda3 parameter")
            else:
                check_replan_lambda3(request.lambda3, "lambda3")
            settings = replace(settings, lambda3=0.0)
        elif request.method:
            check_method(request.method)
            settings = replace(settings, method=request.method)
        if request.seed >= 0:
            settings = replace(settings, seed=int(request.seed))
        if not (request.time_limit < 0):  # 0 = none, > 0 = limit, NaN/inf rejected by validated()
            settings = replace(settings, time_limit=float(request.time_limit))
        if not replan and not (request.lambda3 < 0):  # negative = the node's; NaN/inf below
            settings = replace(settings, lambda3=float(request.lambda3))
        settings = settings.validated()
        exhaustive_limit = float(self.get_parameter("exhaustive_time_limit").value)
        enumerating = settings.method in ("exhaustive", "exact")
        if enumerating and settings.time_limit == 0 and exhaustive_limit > 0:
            settings = replace(settings, time_limit=exhaustive_limit)
        return settings

    # -------------------------------------------------------------- publishing

    def _publish(self, structure_msg: FlightStructureMsg, structure: FlightStructure) -> None:
        with self._publish_lock:
            self._last_published = structure
            self._structure_pub.publish(structure_msg)
            frame = self.get_parameter("marker_frame").value
            self._marker_pub.publish(
                conversions.markers(structure, structure_msg.header.stamp, frame)
            )

    def _new_structure_id(self) -> str:
        with self._publish_lock:
            self._layouts += 1
            return f"{self._layouts}-{uuid.uuid4().hex[:12]}"

    def _publish_file(self, structure: FlightStructure, document: dict) -> None:
        method = document.get("method", "file")
        seed = document.get("seed", -1)
        if not isinstance(method, str) or len(method) > 32:
            method = "file"
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            seed = -1
        msg = conversions.structure_to_msg(
            structure,
            self.get_clock().now().to_msg(),
            self._new_structure_id(),
            lambda1=float(document.get("lambda1", self.get_parameter("lambda1").value)),
            lambda2=float(document.get("lambda2", self.get_parameter("lambda2").value)),
            lambda3=float(document.get("lambda3", self.get_parameter("lambda3").value)),
            method=method or "file",
            seed=seed,
        )
        self._publish(msg, structure)
        self.get_logger().info(
            "published structure file "
            f"{display_path(self.get_parameter('structure_file').value)}: "
            f"{structure.n} modules, structure_id {msg.structure_id}"
        )

    def _on_publish_file(self, _request, response):
        path = self.get_parameter("structure_file").value
        if not path:
            response.success, response.message = False, "the structure_file parameter is empty"
            return response
        try:
            structure, document = self._load_structure_file(path)
        except ModquadError as error:
            self.get_logger().warning(f"structure file rejected: {error}")
            response.success, response.message = False, str(error)
            return response
        self._publish_file(structure, document)
        response.success = True
        response.message = f"published {display_path(path)} ({structure.n} modules)"
        return response

    # -------------------------------------------------------------- planning

    def _run_plan(
        self,
        request,
        reply,
        progress: Callable[[Progress], None] | None = None,
        cancelled: Callable[[], bool] = lambda: False,
    ):
        """Plan for a service request or action goal and fill ``reply`` (same fields)."""
        if not request.modules:  # a client's probe (service_client): answered at once, quietly
            reply.success, reply.message = False, PROBE_MESSAGE
            self.get_logger().debug("empty request (a probe) answered")
            return reply, None
        if not self._plan_lock.acquire(blocking=False):
            self.get_logger().warning(
                f"plan request refused: {BUSY_MESSAGE}", throttle_duration_sec=BUSY_LOG_PERIOD
            )
            reply.success, reply.message = False, BUSY_MESSAGE
            return reply, None
        try:
            try:
                if request.source not in SOURCES:
                    raise SettingsError(
                        f"unknown source {request.source}: 0 scratch, 1 given, 2 last published"
                    )
                replanning = request.source != PlanStructure.Request.SOURCE_SCRATCH
                modules = modules_from_msgs(request.modules)
                settings = self._request_settings(request, replan=replanning)
                self.get_logger().info(
                    f"planning {len(modules)} modules with {settings.method} (seed "
                    f"{settings.seed}, "
                    f"time limit {settings.time_limit} s)"
                )
                replan = None
                if not replanning:
                    result = plan(
                        modules,
                        settings,
                        progress=progress,
                        should_stop=lambda: self._shutting_down.is_set() or cancelled(),
                    )
                else:
                    replan, result = self._replan(request, modules, settings)
            except NoOverActuatedLayoutError as error:
                self.get_logger().warning(f"plan request rejected: {error}")
                reply.success, reply.stopped_by = False, error.stopped_by
                stopping = self._shutting_down.is_set()
                reply.message = "the planner node is shutting down" if stopping else str(error)
                return reply, None
            except ModquadError as error:
                self.get_logger().warning(f"plan request rejected: {error}")
                reply.success, reply.message = False, str(error)
                return reply, None
            except Exception as error:  # keep serving; the reason goes back to the client
                reason = short_reason(error)
                self.get_logger().error(f"plan failed: {reason}")
                reply.success, reply.message = False, f"internal error: {reason}"
                return reply, None
        finally:
            self._plan_lock.release()
        conversions.fill_plan_reply(
            reply, result, self.get_clock().now().to_msg(), self._new_structure_id()
        )
        if replan is not None:
            conversions.fill_replan_reply(reply, replan)
            reply.message = replan_note(result.settings.lambda1, result.settings.lambda2)
        else:
            reply.moves = -1
        if self._shutting_down.is_set():
            reply.success, reply.message = False, "the planner node is shutting down"
            return reply, None
        if result.stopped_by == StopReason.CANCELLED:
            reply.success = False
            reply.message = (
                f"cancelled after {result.generations} generations; the structure is the best so "
                "far "
                "(not published)"
            )
            return reply, result
        self._publish(reply.structure, result.structure)
        self.get_logger().info(
            f"planned {result.structure.n} modules: fitness {result.fitness:.6g}, "
            f"{result.evaluations} "
            f"evaluations, {result.wall_time:.3f} s, stopped by {result.stopped_by}; structure_id "
            f"{reply.structure.structure_id}"
        )
        return reply, result

    def _replan(self, request, modules, settings: PlannerSettings):
        """Re-plan from the given or the last published structure (request.source)."""
        if request.source == PlanStructure.Request.SOURCE_GIVEN:
            try:  # every field, module_size in its named range included, before any planning
                current = structure_from_msg(request.current_structure)
            except ModquadError as error:
                raise StructureError(f"current_structure: {error}") from None
        else:
            with self._publish_lock:
                current = self._last_published
            if current is None:
                raise ModquadError(
                    "source is the last published structure, but none was published yet"
                )
        seed = settings.seed
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % SEED_BOUND)
        replan_settings = ReconfigureSettings(
            max_moves=None if request.max_moves < 0 else int(request.max_moves),
            pareto=bool(request.pareto),
            lambda1=settings.lambda1,
            lambda2=settings.lambda2,
            hover_constraint=settings.hover_constraint,
            time_limit=settings.time_limit,
        )
        self.get_logger().info(
            f"re-planning {len(modules)} modules from {current.n} (max_moves {request.max_moves})"
        )
        replan = reconfigure(current, modules, replan_settings, np.random.default_rng(seed))
        return replan, plan_result(replan, settings, seed)

    def _on_plan_service(self, request, response):
        reply, _ = self._run_plan(request, response)
        return reply

    def _execute_goal(self, goal_handle):
        last = [0.0]

        def progress(p: Progress) -> None:
            now = time.monotonic()
            if now - last[0] < FEEDBACK_PERIOD:
                return
            last[0] = now
            bound = math.nan if p.upper_bound is None else float(p.upper_bound)
            feedback = PlanStructureAction.Feedback(
                generation=int(p.generation),
                best_fitness=float(p.best_fitness),
                evaluations=int(p.evaluations),
                upper_bound=bound,
                gap=certified_gap(float(p.best_fitness), bound, ""),
            )
            goal_handle.publish_feedback(feedback)

        reply, _ = self._run_plan(
            goal_handle.request,
            PlanStructureAction.Result(),
            progress=progress,
            cancelled=lambda: goal_handle.is_cancel_requested,
        )
        if reply.stopped_by == StopReason.CANCELLED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif reply.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return reply

    def shutdown(self, timeout: float = 10.0) -> bool:
        """Stop a running plan (it ends at its next generation and its client gets success =
        false) and wait up to ``timeout`` s for it; True when no plan runs any more.
        """
        self._shutting_down.set()
        if self._plan_lock.acquire(blocking=False):
            self._plan_lock.release()
            return True
        if not self._plan_lock.acquire(timeout=timeout):
            return False
        self._plan_lock.release()
        # The planning thread sends its answer after the callback returns; rclpy's
        # Executor.shutdown does not wait for that, so give it a moment.
        time.sleep(0.2)
        return True


def _stop_planning(node: PlannerNode) -> int:
    node.get_logger().info("shutting down")
    if not node.shutdown():  # a running plan is stopped and its client answered first
        print(f"{NODE_NAME}: a plan did not stop within 10 s", file=sys.stderr)
    return 0


def main(args=None) -> int:
    """Spin the node until SIGINT (Ctrl-C) or SIGTERM (exit 0), or exit 2 with the reason when a
    start-up parameter is invalid. Plans run on one of the executor's threads, the rest on others.
    """
    return spin_node(PlannerNode, NODE_NAME, args, threads=4, on_stop=_stop_planning)


if __name__ == "__main__":
    raise SystemExit(main())
