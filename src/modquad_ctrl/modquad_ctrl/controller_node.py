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
``reset`` that keeps the same structure is not visible here: the reference time runs on.) With ``trajectory:=external`` the
last /reference received is held; until one arrives the node holds the position of the first
/odom, level.

Control law, allocation and kinematics are in the core (:mod:`.controller`, :mod:`.allocation`);
message conversion in :mod:`.conversions`.
"""

from __future__ import annotations

from dataclasses import dataclass

from geometry_msgs.msg import WrenchStamped
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from modquad_opt.conversions import structure_from_msg
from modquad_common.errors import ModquadError
from modquad_common.ros.messages import module_command_array
from modquad_common.ros.callback_guard import GuardedNode
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.parameters import float_descriptor
from modquad_common.ros.qos import LATCHED_QOS
from modquad_common.ros.throttle import WARN_PERIOD
from modquad_common.stamps import (
    DEFAULT_FUTURE_STAMP_TOLERANCE,
    FUTURE_STAMP_TOLERANCE_RANGE,
    FutureStampError,
    check_stamp_not_ahead,
    stamp_ns,
)
from modquad_sim.dynamics import StructureBody

from .allocation import UnderActuatedError
from .controller import ControlParams, Controller, Gains
from .conversions import (
    reference_from_msg,
    reference_msg,
    state_from_odometry,
    wrench_msg,
)
from .trajectories import TRAJECTORY_NAMES, Hover, Reference, make_trajectory

TRAJECTORY_CHOICES = TRAJECTORY_NAMES + ("external",)
GAIN_NAMES = ("position_frequency", "position_damping", "integral_ratio", "integral_limit", "attitude_frequency", "attitude_damping")


_DEFAULT_GAINS = Gains()

#: name -> (default, descriptor). The gains are dynamic; the rest is read-only.
PARAMETERS: dict[str, tuple[object, ParameterDescriptor]] = {
    "control_rate": (100.0, float_descriptor("Hz, rate of /odom and /module_commands (shared control.yaml)", 1.0, 1000.0)),
    "trajectory": (
        "hover",
        ParameterDescriptor(
            description="reference: hover, circle, six_dof (built in) or external (subscribe /reference)",
            additional_constraints="one of: " + ", ".join(TRAJECTORY_CHOICES),
            read_only=True,
        ),
    ),
    "height": (1.0, float_descriptor("m, world z of the built-in trajectories", 0.0, 100.0)),
    "position_frequency": (_DEFAULT_GAINS.position_frequency, float_descriptor("rad/s, position loop natural frequency", 0.01, 50.0, False)),
    "position_damping": (_DEFAULT_GAINS.position_damping, float_descriptor("position loop damping ratio", 0.05, 10.0, False)),
    "integral_ratio": (_DEFAULT_GAINS.integral_ratio, float_descriptor("Ki = M wp^3 ratio; 0 = PD; < 2 position_damping", 0.0, 20.0, False)),
    "integral_limit": (_DEFAULT_GAINS.integral_limit, float_descriptor("m s, anti wind-up bound of the position-error integral", 0.0, 10.0, False)),
    "attitude_frequency": (_DEFAULT_GAINS.attitude_frequency, float_descriptor("rad/s, attitude loop natural frequency", 0.01, 100.0, False)),
    "attitude_damping": (_DEFAULT_GAINS.attitude_damping, float_descriptor("attitude loop damping ratio", 0.05, 10.0, False)),
    "world_frame": ("world", ParameterDescriptor(description="frame of /reference", read_only=True)),
    "structure_frame": ("structure", ParameterDescriptor(description="frame of /module_commands and /wrench_cmd", read_only=True)),
    # its commands carry the /odom stamp: a future one would outlive the simulator's timeout
    "future_stamp_tolerance": (
        DEFAULT_FUTURE_STAMP_TOLERANCE,
        float_descriptor(
            "s; an /odom stamped later than the node clock (/clock under use_sim_time) + this "
            "is rejected", *FUTURE_STAMP_TOLERANCE_RANGE, False,
        ),
    ),
}


def gains_from(values: dict[str, object]) -> Gains:
    """Gains of the parameter values (raises GainsError)."""
    return Gains(**{name: float(values[name]) for name in GAIN_NAMES})  # type: ignore[arg-type]


def check_parameters(values: dict[str, object]) -> str | None:
    """Why the parameter values are not acceptable together (None when they are)."""
    if values["trajectory"] not in TRAJECTORY_CHOICES:
        return f"trajectory must be one of {', '.join(TRAJECTORY_CHOICES)}, got {values['trajectory']!r}"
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
        self.period = 1.0 / float(values["control_rate"])
        self.mode = str(values["trajectory"])
        self.trajectory = None if self.mode == "external" else make_trajectory(self.mode, float(values["height"]))
        self.world_frame, self.structure_frame = str(values["world_frame"]), str(values["structure_frame"])
        self.flight: Flight | None = None
        self.pending: Flight | None = None  # a newer structure the simulator has not taken yet
        self.external: Reference | None = None

        self.command_pub = self.create_publisher(ModuleCommandArray, "module_commands", 10)
        self.wrench_pub = self.create_publisher(WrenchStamped, "wrench_cmd", 10)
        self.reference_pub = None
        if self.mode == "external":
            self.create_subscription(MultiDOFJointTrajectory, "reference", self._on_reference, 10)
        else:
            self.reference_pub = self.create_publisher(MultiDOFJointTrajectory, "reference", 10)
        self.create_subscription(FlightStructureMsg, "flight_structure", self._on_structure, LATCHED_QOS)
        self.create_subscription(Odometry, "odom", self._on_odom, 10)
        self.create_subscription(ModuleStateArray, "module_states", self._on_module_states, 10)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.get_logger().info(
            f"controller ready: trajectory {self.mode}, control {1 / self.period:g} Hz; waiting for /flight_structure"
        )

    # ------------------------------------------------------------------ parameters
    def _values(self) -> dict[str, object]:
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name in PARAMETERS if self.has_parameter(name)}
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
            StructureBody.from_structure(structure)  # finite M and J_S, as the simulator demands
            params = ControlParams.from_structure(structure)
        except UnderActuatedError as error:
            self.get_logger().error(f"cannot fly structure {msg.structure_id!r}: {error}")
            if self.flight is None or self.flight.start_ns is None:
                self.flight = None  # the simulator takes it at once: stop commanding
            return
        except ModquadError as error:
            self._warn(f"rejected /flight_structure {msg.structure_id!r}: {error}")
            return
        flight = Flight(msg.structure_id, Controller(params, self.gains))
        summary = f"structure {msg.structure_id!r} ({structure.n} modules, {structure.total_mass:.2f} kg)"
        if self.flight is None or self.flight.start_ns is None:
            self.flight, self.pending = flight, None
            self.get_logger().info(f"controlling {summary}")
        else:
            self.pending = flight
            self.get_logger().info(f"{summary} pending: flying {self.flight.structure_id!r} until the simulator takes it")

    def _on_module_states(self, msg: ModuleStateArray) -> None:
        if self.pending is not None and msg.structure_id == self.pending.structure_id:
            self.flight, self.pending = self.pending, None
            self.get_logger().info(f"controlling structure {msg.structure_id!r} (the simulator took it)")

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
        try:
            state = state_from_odometry(msg)
            if flight.start_ns is None:
                flight.start_ns = stamp
                flight.hold = Hover(tuple(state[0:3].tolist()))
            t = (stamp - flight.start_ns) * 1e-9
            reference = self._reference(flight, t)
            output = flight.controller.step(state, reference, self.period)
        except ModquadError as error:
            self._warn(f"rejected /odom: {error}")
            return
        messages = (
            module_command_array(output.command, flight.structure_id, msg.header.stamp, self.structure_frame),
            wrench_msg(output.wrench, msg.header.stamp, self.structure_frame),
            None if self.reference_pub is None else reference_msg(reference, msg.header.stamp, self.world_frame),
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
