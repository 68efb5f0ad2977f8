"""controller_node: flies the current flight structure along a reference (thin ROS layer).

Subscribes ``/flight_structure`` (reliable + transient local), ``/odom`` (pose world, twist in
the structure frame) and, with ``trajectory:=external``, ``/reference``. It computes on every
/odom (not on a timer: DESIGN.md "Time and lockstep") and answers with ``/module_commands``
stamped with that /odom's stamp and the current structure_id, ``/wrench_cmd`` (the desired body
wrench, structure frame) and, unless the reference is external, ``/reference`` (the setpoint it
tracks, with velocity and acceleration). A re-sent /odom (same stamp) gets the same answer again
without stepping the controller.

A new structure is taken at once while the current one has not flown yet (no /odom answered);
otherwise it is held pending and taken when the simulator flies it (its ``/module_states`` carry
the new structure_id: the simulator switches only at a ``reset``), so controller and simulator
never fly different layouts. The reference time is the /odom stamp minus the stamp of the first
/odom of the structure; taking a structure restarts it and clears the controller's memory. (A
``reset`` that keeps the same structure is not visible here: the reference time runs on.) With
``trajectory:=external`` the last /reference received is held; until one arrives the node holds
the position of the first /odom, level.

Control law, allocation and kinematics are in the core (:mod:`.controller`, :mod:`.allocation`);
message conversion in :mod:`.conversions`.

Faults (README "Faults"): every ``/module_states`` (modquad_msgs/ModuleStateArray) of the flown
structure sets the controller's module availability (health, available max thrust, applied
actuator state); the command answering an /odom uses the newest one received before it. The
simulator publishes /module_states t_k right after /odom t_k, so a fault that strikes in the
period before t_k is allocated around from the answer to /odom t_k or t_k+1: a detection latency
of at most 1 control period (the /module_states subscription is created first, so the executor
takes a waiting /module_states t_k before /odom t_k+1). Each change of the module health is
logged once.

Status: ``~/status`` (std_msgs/String, latched) is re-published when it changes:
``"<allocation status>; <modules>[; failsafe: <reason>]"``, e.g.
``"ok; healthy"``, ``"ok; module m03 dead"``, ``"weight_not_carried; module 1 weak (2 N), ..."``,
``"under_actuated; module m04 dead; the remaining modules are collinear: thrust cut"``.

Failsafes: an /odom with NaN/inf entries, or no /odom for ``odom_timeout`` s of the node's clock
(checked every control period on a timer of that clock; with ``use_sim_time`` it only advances
with /clock, so a lockstep simulator that waits never trips it), commands the hover wrench of the
last good attitude (throttled warnings); the next good /odom recovers.
"""

from __future__ import annotations

from dataclasses import dataclass

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from modquad_common.errors import ModquadError
from modquad_common.ros.callback_guard import GuardedNode
from modquad_common.ros.messages import module_command_array
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.parameters import describe, float_descriptor
from modquad_common.ros.qos import LATCHED_QOS
from modquad_common.ros.structure_msgs import structure_from_msg
from modquad_common.ros.throttle import WARN_PERIOD
from modquad_common.stamps import (
    check_stamp_not_ahead,
    DEFAULT_FUTURE_STAMP_TOLERANCE,
    FUTURE_STAMP_TOLERANCE_RANGE,
    FutureStampError,
    stamp_ns,
)
from modquad_common.structure import check_mass_properties
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray

from .allocation import UnderActuatedError
from .allocators import ALLOCATION_METHODS, DEFAULT_ALLOCATION
from .controller import (
    Controller,
    ControlParams,
    FEEDFORWARD_MODELS,
    GAIN_MODES,
    Gains,
    GainsError,
)
from .conversions import reference_from_msg, reference_msg, state_from_odometry, wrench_msg
from .fault_tolerant import FaultStatus, ModuleAvailability, updated_availability
from .priority import DEFAULT_PRIORITY, Priority, PRIORITY_ORDERS
from .trajectories import Hover, make_trajectory, Reference, TRAJECTORY_NAMES

TRAJECTORY_CHOICES = TRAJECTORY_NAMES + ("external",)
GAIN_NAMES = (
    "position_frequency",
    "position_damping",
    "integral_ratio",
    "integral_limit",
    "attitude_frequency",
    "attitude_damping",
)
#: Gain-model parameters (dynamic, like the gains): strings and the nominal mass / inertia.
MODEL_NAMES = ("gain_mode", "nominal_mass", "nominal_inertia", "feedforward_model")


def _choice(description: str, choices: tuple[str, ...], read_only: bool) -> ParameterDescriptor:
    return describe(description, constraints="one of: " + ", ".join(choices), read_only=read_only)


_DEFAULT_GAINS = Gains()

#: name -> (default, descriptor). The gains are dynamic; the rest is read-only.
PARAMETERS: dict[str, tuple[object, ParameterDescriptor]] = {
    "control_rate": (
        100.0,
        float_descriptor(
            "Hz, rate of /odom and /module_commands (shared control.yaml)", 1.0, 1000.0
        ),
    ),
    "trajectory": (
        "hover",
        ParameterDescriptor(
            description=(
                "reference: hover, circle, six_dof (built in) or external (subscribe /reference)"
            ),
            additional_constraints="one of: " + ", ".join(TRAJECTORY_CHOICES),
            read_only=True,
        ),
    ),
    "height": (1.0, float_descriptor("m, world z of the built-in trajectories", 0.0, 100.0)),
    "position_frequency": (
        _DEFAULT_GAINS.position_frequency,
        float_descriptor("rad/s, position loop natural frequency", 0.01, 50.0, False),
    ),
    "position_damping": (
        _DEFAULT_GAINS.position_damping,
        float_descriptor("position loop damping ratio", 0.05, 10.0, False),
    ),
    "integral_ratio": (
        _DEFAULT_GAINS.integral_ratio,
        float_descriptor("Ki = M wp^3 ratio; 0 = PD; < 2 position_damping", 0.0, 20.0, False),
    ),
    "integral_limit": (
        _DEFAULT_GAINS.integral_limit,
        float_descriptor(
            "m s, anti wind-up bound of the position-error integral", 0.0, 10.0, False
        ),
    ),
    "attitude_frequency": (
        _DEFAULT_GAINS.attitude_frequency,
        float_descriptor("rad/s, attitude loop natural frequency", 0.01, 100.0, False),
    ),
    "attitude_damping": (
        _DEFAULT_GAINS.attitude_damping,
        float_descriptor("attitude loop damping ratio", 0.05, 10.0, False),
    ),
    "allocation": (
        DEFAULT_ALLOCATION,
        _choice(
            "thrust_limited (min sum |F|^2 with |F_i| <= available max thrust) or min_norm (pinv)",
            ALLOCATION_METHODS,
            True,
        ),
    ),
    "allocation_priority": (
        DEFAULT_PRIORITY.order,
        _choice(
            "what thrust_limited keeps first of a demand out of reach: the weight support along "
            "world z (weight_first) or the torque (torque_first), then the other, then the "
            "horizontal force",
            tuple(PRIORITY_ORDERS),
            True,
        ),
    ),
    "allocation_priority_margin": (
        DEFAULT_PRIORITY.margin,
        float_descriptor(
            "share of a cut priority level's largest reachable fraction given to the levels "
            "below it",
            0.0,
            0.99,
            True,
        ),
    ),
    "gain_mode": (
        _DEFAULT_GAINS.gain_mode,
        _choice(
            "scaled (per-structure M, J_S) or fixed (nominal_mass, nominal_inertia)",
            GAIN_MODES,
            False,
        ),
    ),
    "nominal_mass": (
        _DEFAULT_GAINS.nominal_mass,
        float_descriptor(
            "kg, mass of the fixed gains and of feedforward_model nominal", 0.01, 10000.0, False
        ),
    ),
    "nominal_inertia": (
        list(_DEFAULT_GAINS.nominal_inertia),
        float_descriptor(
            "kg m^2, 3 principal moments (x, y, z) of the fixed gains / nominal feed-forward",
            1e-6,
            1e5,
            False,
        ),
    ),
    "feedforward_model": (
        _DEFAULT_GAINS.feedforward_model,
        _choice(
            "M and J_S of the feed-forward and gyroscopic terms: true, nominal or none",
            FEEDFORWARD_MODELS,
            False,
        ),
    ),
    "odom_timeout": (
        0.5,
        float_descriptor(
            "s of the node's clock without /odom before the hover failsafe (0 = off)", 0.0, 60.0
        ),
    ),
    "world_frame": (
        "world",
        ParameterDescriptor(description="frame of /reference", read_only=True),
    ),
    "structure_frame": (
        "structure",
        ParameterDescriptor(
            description="frame of /module_commands and /wrench_cmd", read_only=True
        ),
    ),
    # its commands carry the /odom stamp: a future one would outlive the simulator's timeout
    "future_stamp_tolerance": (
        DEFAULT_FUTURE_STAMP_TOLERANCE,
        float_descriptor(
            "s; an /odom stamped later than the node clock (/clock under use_sim_time) + this "
            "is rejected",
            *FUTURE_STAMP_TOLERANCE_RANGE,
            False,
        ),
    ),
}


def gains_from(values: dict[str, object]) -> Gains:
    """Gains of the parameter values (raises GainsError)."""
    inertia = tuple(float(v) for v in values["nominal_inertia"])  # type: ignore[union-attr]
    if len(inertia) != 3:
        raise GainsError(
            f"nominal_inertia must be 3 principal moments (kg m^2), got {len(inertia)} values"
        )
    return Gains(
        **{name: float(values[name]) for name in GAIN_NAMES},  # type: ignore[arg-type]
        gain_mode=str(values["gain_mode"]),
        nominal_mass=float(values["nominal_mass"]),  # type: ignore[arg-type]
        nominal_inertia=inertia,  # type: ignore[arg-type]
        feedforward_model=str(values["feedforward_model"]),
    )


def priority_from(values: dict[str, object]) -> Priority:
    """The allocation priority of the parameter values (raises PriorityError)."""
    margin = float(values["allocation_priority_margin"])  # type: ignore[arg-type]
    return Priority(str(values["allocation_priority"]), margin)


def check_parameters(values: dict[str, object]) -> str | None:
    """Why the parameter values are not acceptable together (None when they are)."""
    if values["trajectory"] not in TRAJECTORY_CHOICES:
        return (
            f"trajectory must be one of {', '.join(TRAJECTORY_CHOICES)}, "
            f"got {values['trajectory']!r}"
        )
    if values["allocation"] not in ALLOCATION_METHODS:
        choices = ", ".join(ALLOCATION_METHODS)
        return f"allocation must be one of {choices}, got {values['allocation']!r}"
    if values["allocation_priority"] not in PRIORITY_ORDERS:
        choices = ", ".join(PRIORITY_ORDERS)
        return (
            f"allocation_priority must be one of {choices}, got {values['allocation_priority']!r}"
        )
    try:
        priority_from(values)
    except ModquadError as error:
        return f"allocation_priority_margin: {error}"
    for name in ("world_frame", "structure_frame"):
        if not str(values[name]).strip():
            return f"{name} must not be empty"
    try:
        gains_from(values)
    except ModquadError as error:
        return str(error)
    return None


@dataclass
class Flight:
    """What the node knows about the structure it flies."""

    structure_id: str
    controller: Controller
    start_ns: int | None = None  # stamp of its first /odom
    hold: Reference | None = None  # external mode: setpoint until a /reference arrives
    last_stamp: int | None = None
    last_messages: tuple | None = None
    module_ids: tuple[str, ...] = ()
    health: tuple[int, ...] | None = None  # last health vector seen on /module_states


class ControllerNode(GuardedNode):
    """The controller's ROS boundary: wiring in ``__init__``, tiny callbacks calling the core."""

    def __init__(self) -> None:
        super().__init__("controller_node")
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        values = self._values()
        reason = check_parameters(values)
        if reason:
            raise ModquadError(reason)
        self.gains = gains_from(values)
        self.allocation = str(values["allocation"])
        self.priority = priority_from(values)
        self.period = 1.0 / float(values["control_rate"])
        self.mode = str(values["trajectory"])
        self.trajectory = (
            None
            if self.mode == "external"
            else make_trajectory(self.mode, float(values["height"]))
        )
        self.world_frame, self.structure_frame = (
            str(values["world_frame"]),
            str(values["structure_frame"]),
        )
        self.flight: Flight | None = None
        self.pending: Flight | None = None  # a newer structure the simulator has not taken yet
        self.external: Reference | None = None
        self.odom_timeout = float(values["odom_timeout"])
        self.last_odom_time = None  # node clock at the last /odom
        self.failsafe: str | None = None
        self.status_text = ""

        self.status_pub = self.create_publisher(String, "~/status", LATCHED_QOS)
        self.command_pub = self.create_publisher(ModuleCommandArray, "module_commands", 10)
        self.wrench_pub = self.create_publisher(WrenchStamped, "wrench_cmd", 10)
        self.reference_pub = None
        if self.mode == "external":
            self.create_subscription(MultiDOFJointTrajectory, "reference", self._on_reference, 10)
        else:
            self.reference_pub = self.create_publisher(MultiDOFJointTrajectory, "reference", 10)
        self.create_subscription(
            FlightStructureMsg, "flight_structure", self._on_structure, LATCHED_QOS
        )
        # /module_states before /odom: when both are waiting, the executor takes them in creation
        # order, so the answer to /odom t_k+1 sees /module_states t_k (the stated latency)
        self.create_subscription(ModuleStateArray, "module_states", self._on_module_states, 10)
        self.create_subscription(Odometry, "odom", self._on_odom, 10)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        if self.odom_timeout > 0:
            self.create_timer(self.period, self._check_odom)
        self.get_logger().info(
            f"controller ready: trajectory {self.mode}, control {1 / self.period:g} Hz, "
            f"allocation {self.allocation} ({self.priority.order}, margin "
            f"{self.priority.margin:g}), "
            f"gain_mode {self.gains.gain_mode}, feedforward_model {self.gains.feedforward_model}; "
            "waiting for /flight_structure"
        )

    # ------------------------------------------------------------------ parameters
    def _values(self) -> dict[str, object]:
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        values = {
            name: self.get_parameter(name).value for name in PARAMETERS if self.has_parameter(name)
        }
        values.update({p.name: p.value for p in parameters})
        if all(name in values for name in PARAMETERS):
            reason = check_parameters(values)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters: list[Parameter]) -> None:
        self.gains = gains_from(self._values())
        if self.flight is not None:
            self.flight.controller.gains = self.gains

    # ------------------------------------------------------------------ callbacks
    def _warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=WARN_PERIOD)

    def _on_structure(self, msg: FlightStructureMsg) -> None:
        known = [f.structure_id for f in (self.flight, self.pending) if f is not None]
        if msg.structure_id in known:
            return  # latched re-delivery
        try:
            structure = structure_from_msg(msg)
            check_mass_properties(structure.total_mass, structure.inertia)  # as the dynamics need
            params = ControlParams.from_structure(structure)
        except UnderActuatedError as error:
            self.get_logger().error(f"cannot fly structure {msg.structure_id!r}: {error}")
            if self.flight is None or self.flight.start_ns is None:
                self.flight = None  # the simulator takes it at once: stop commanding
            return
        except ModquadError as error:
            self._warn(f"rejected /flight_structure {msg.structure_id!r}: {error}")
            return
        flight = Flight(
            msg.structure_id,
            Controller(params, self.gains, allocation=self.allocation, priority=self.priority),
            module_ids=tuple(m.id for m in structure.modules),
        )
        summary = (
            f"structure {msg.structure_id!r} "
            f"({structure.n} modules, {structure.total_mass:.2f} kg)"
        )
        if self.flight is None or self.flight.start_ns is None:
            self.flight, self.pending = flight, None
            self.get_logger().info(f"controlling {summary}")
        else:
            self.pending = flight
            self.get_logger().info(
                f"{summary} pending: flying {self.flight.structure_id!r} until the simulator "
                "takes it"
            )

    def _on_module_states(self, msg: ModuleStateArray) -> None:
        if self.pending is not None and msg.structure_id == self.pending.structure_id:
            self.flight, self.pending = self.pending, None
            self.get_logger().info(
                f"controlling structure {msg.structure_id!r} (the simulator took it)"
            )
        flight = self.flight
        if flight is None or msg.structure_id != flight.structure_id:
            return
        n = flight.controller.params.n
        arrays = (msg.tilt, msg.twist, msg.thrust, msg.available_max_thrust, msg.health)
        if any(len(a) != n for a in arrays):
            self._warn(
                f"rejected /module_states: {n} modules expected, got arrays of "
                f"{[len(a) for a in arrays]}"
            )
            return
        current = flight.controller.availability
        try:
            # the same object while nothing the allocation uses changed: no re-prepare per cycle
            availability = updated_availability(
                current,
                np.asarray(msg.available_max_thrust, dtype=np.float64),
                np.asarray(msg.health, dtype=np.int64),
                np.column_stack((msg.tilt, msg.twist, msg.thrust)),
            )
        except ModquadError as error:
            self._warn(f"rejected /module_states: {error}")
            return
        if availability is current:
            return
        flight.controller.set_availability(availability)
        health = tuple(availability.health.tolist())
        if health != flight.health:
            if flight.health is not None or any(health):
                self.get_logger().warning(
                    f"module health of {flight.structure_id!r}: "
                    f"{availability.describe(flight.module_ids)}"
                )
            flight.health = health

    def _set_status(self, flight: Flight, status: FaultStatus) -> None:
        controller = flight.controller
        availability = controller.availability or ModuleAvailability.healthy(
            controller.params.max_thrusts
        )
        text = f"{status.value}; {availability.describe(flight.module_ids)}"
        if status is FaultStatus.UNDER_ACTUATED:
            text += f"; {controller.allocator.under_actuated_reason}: thrust cut (safe action)"
        if self.failsafe:
            text += f"; failsafe: {self.failsafe}"
        if text == self.status_text:
            return
        self.status_text = text
        self.status_pub.publish(String(data=text))
        # one call site per severity (rclpy's rule)
        if status is FaultStatus.UNDER_ACTUATED:
            self.get_logger().error(f"status: {text}")
        elif status is not FaultStatus.OK or self.failsafe:
            self.get_logger().warning(f"status: {text}")
        else:
            self.get_logger().info(f"status: {text}")

    def _check_odom(self) -> None:
        """Timer on the node's clock: the hover failsafe when /odom is stale."""
        flight = self.flight
        if flight is None or flight.start_ns is None or self.last_odom_time is None:
            return
        now = self.get_clock().now()
        silent = (now - self.last_odom_time).nanoseconds * 1e-9
        if silent <= self.odom_timeout:
            return
        self.failsafe = f"no /odom for {silent:.2f} s"
        self._warn(
            f"stale odometry ({self.failsafe}): commanding the hover wrench of the last good "
            "attitude"
        )
        output = flight.controller.hover()
        stamp = now.to_msg()
        self.command_pub.publish(
            module_command_array(output.command, flight.structure_id, stamp, self.structure_frame)
        )
        self.wrench_pub.publish(wrench_msg(output.wrench, stamp, self.structure_frame))
        self._set_status(flight, output.status)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            self.external = reference_from_msg(msg)
        except ModquadError as error:
            self._warn(f"rejected /reference: {error}")

    def _on_odom(self, msg: Odometry) -> None:
        flight = self.flight
        if flight is None:
            self._warn("got /odom but no flyable /flight_structure yet")
            return
        stamp = stamp_ns(msg.header.stamp)
        if stamp == flight.last_stamp and flight.last_messages is not None:
            self._publish(flight.last_messages)  # a re-sent /odom: the same answer
            return
        tolerance_ns = round(float(self.get_parameter("future_stamp_tolerance").value) * 1e9)
        try:  # its own throttled line: a stamp attack is not hidden behind other warnings
            now_ns = self.get_clock().now().nanoseconds
            check_stamp_not_ahead(stamp, now_ns, tolerance_ns, "the node clock")
        except FutureStampError as error:
            self.get_logger().warning(
                f"rejected /odom: {error}", throttle_duration_sec=WARN_PERIOD
            )
            return
        self.last_odom_time = self.get_clock().now()
        try:
            state = state_from_odometry(msg)
        except ModquadError as error:
            if flight.start_ns is None:
                self._warn(f"rejected /odom: {error}")
                return
            # in flight: hover at the last good attitude, answered with this /odom's stamp so a
            # lockstep simulator goes on
            self.failsafe = f"bad /odom ({error})"
            self._warn(f"{self.failsafe}: commanding the hover wrench of the last good attitude")
            output = flight.controller.hover()
            reference = None
        else:
            try:
                if flight.start_ns is None:
                    flight.start_ns = stamp
                    flight.hold = Hover(tuple(state[0:3].tolist()))
                t = (stamp - flight.start_ns) * 1e-9
                reference = self._reference(flight, t)
                output = flight.controller.step(state, reference, self.period)
            except ModquadError as error:
                self._warn(f"rejected /odom: {error}")
                return
            if self.failsafe:
                self.get_logger().info(
                    f"good /odom again after the failsafe ({self.failsafe}): tracking resumes"
                )
                self.failsafe = None
        self._set_status(flight, output.status)
        messages = (
            module_command_array(
                output.command, flight.structure_id, msg.header.stamp, self.structure_frame
            ),
            wrench_msg(output.wrench, msg.header.stamp, self.structure_frame),
            None
            if self.reference_pub is None or reference is None
            else reference_msg(reference, msg.header.stamp, self.world_frame),
        )
        flight.last_stamp, flight.last_messages = stamp, messages
        self._publish(messages)

    # ------------------------------------------------------------------ actions
    def _reference(self, flight: Flight, t: float) -> Reference:
        if self.trajectory is not None:
            return self.trajectory.sample(t)
        if self.external is None:
            self._warn("no /reference received yet: holding the first /odom position")
            return flight.hold.sample(t)
        return self.external

    def _publish(self, messages: tuple) -> None:
        command, wrench, reference = messages
        self.command_pub.publish(command)
        self.wrench_pub.publish(wrench)
        if reference is not None:
            self.reference_pub.publish(reference)


def main(args: list[str] | None = None) -> int:
    """Spin until SIGINT / SIGTERM (exit 0); exit 2 with the reason on an invalid parameter."""
    return spin_node(ControllerNode, "controller_node", args)


if __name__ == "__main__":
    raise SystemExit(main())
