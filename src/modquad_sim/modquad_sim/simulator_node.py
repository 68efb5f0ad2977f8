"""simulator_node: flies the current flight structure and publishes its state (thin ROS layer).

Subscribes ``/flight_structure`` (reliable + transient local) and ``/module_commands``; publishes
``/odom`` (noisy), ``/ground_truth/odom``, ``/module_states``, ``/structure_markers`` and
``/clock`` (sim time, which this node owns; its own timers run on the wall clock). Services
``reset`` (std_srvs/Trigger): back to the initial pose at rest, flying the newest structure,
every module repaired; ``~/inject_fault`` (modquad_msgs/InjectFault): make a module dead, weak
or stuck now or at a later sim time. ``/module_states`` (modquad_msgs/ModuleStateArray) carries
each module's applied actuator state, available max thrust and health code.

Faults and disturbances are parameters too (``faults``: "id:time:kind[:factor]" strings, times
in s after the flight start; wind, gusts, payload step: see config/simulator.yaml). Each fault is
logged once, when it strikes.

A new structure takes effect at once while no command has been applied since the last
load/reset; afterwards it waits for ``reset`` (re-docking in flight is not physical).

Time modes (parameter ``time_mode``):

* ``realtime``: a wall-clock timer at ``control_rate`` integrates one control period of physics
  (``physics_rate`` RK4 steps per second of sim time) and publishes.
* ``lockstep`` (DESIGN.md): publish ``/odom`` stamped t_k, wait for ``/module_commands`` stamped
  t_k, integrate one control period, publish t_k+1. Deterministic for a given seed; while no
  answer comes, the same /odom message is re-sent every ``lockstep_resend_period`` wall seconds.

All physics, faults and noise are in the core (:mod:`.simulation`); messages are converted in
:mod:`.conversions`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import importlib.util
import math
import time

from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from modquad_common.errors import ModquadError
from modquad_common.inventory import check_module_id
from modquad_common.limits import quote
from modquad_common.rates import physics_substeps
from modquad_common.ros.callback_guard import GuardedNode
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.parameters import describe, float_descriptor
from modquad_common.ros.qos import LATCHED_QOS
from modquad_common.ros.structure_msgs import structure_from_msg
from modquad_common.ros.throttle import KeyedThrottle, WARN_PERIOD
from modquad_common.stamps import (
    check_stamp_not_ahead,
    DEFAULT_FUTURE_STAMP_TOLERANCE,
    FUTURE_STAMP_TOLERANCE_RANGE,
    FutureStampError,
)
from modquad_msgs.msg import FlightStructure as FlightStructureMsg
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray
from modquad_msgs.srv import InjectFault

from .actuators import ActuatorParams
from .conversions import (
    clear_markers_msg,
    clock_msg,
    command_from_msg,
    CommandMismatchError,
    module_states_msg,
    odometry_msg,
    PeriodMessages,
    thrust_markers_msg,
    transform_msg,
)
from .disturbances import (
    DEFAULT_GUST_SAMPLE_PERIOD,
    DEFAULT_GUST_TIME_CONSTANT,
    Disturbances,
    GustParams,
    Payload,
)
from .dynamics import StructureBody
from .errors import CommandError, SimSettingsError, SimulationDivergedError
from .faults import FAULT_KINDS, FaultError, flight_time_of, ModuleFault, parse_faults
from .sensors import (
    DEFAULT_ATTITUDE_STD,
    DEFAULT_POSITION_STD,
    DEFAULT_RATE_STD,
    DEFAULT_VELOCITY_STD,
    MAX_ATTITUDE_STD,
    MAX_POSITION_STD,
    MAX_RATE_STD,
    MAX_VELOCITY_STD,
    NoiseParams,
)
from .simulation import SimConfig, Simulator

#: TF (world -> structure) is published when tf2 messages are importable (not in the PyPI
#: wheels; a full ROS install has them).
TF_AVAILABLE = importlib.util.find_spec("tf2_msgs") is not None
if TF_AVAILABLE:
    from tf2_msgs.msg import TFMessage

TIME_MODES = ("realtime", "lockstep")


def _read_only(description: str) -> ParameterDescriptor:
    return describe(description, read_only=True)


#: name -> (default, descriptor). Dynamic (read_only=False): the noise stds and command_timeout.
PARAMETERS: dict[str, tuple[object, ParameterDescriptor]] = {
    "control_rate": (
        100.0,
        float_descriptor(
            "Hz, rate of /odom and /module_commands (shared control.yaml)", 1.0, 1000.0
        ),
    ),
    "physics_rate": (
        1000.0,
        float_descriptor(
            "Hz, RK4 steps per second of sim time; a multiple of control_rate", 1.0, 100000.0
        ),
    ),
    "time_mode": (
        "realtime",
        ParameterDescriptor(
            description=(
                "realtime (wall-clock paced) or lockstep (waits for each command, DESIGN.md)"
            ),
            additional_constraints="one of: realtime, lockstep",
            read_only=True,
        ),
    ),
    "seed": (
        0,
        ParameterDescriptor(
            description="seed of the measurement noise generator",
            read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)],
        ),
    ),
    "thrust_time_constant": (
        0.04,
        float_descriptor("s, first-order lag of module thrust", 1e-4, 10.0),
    ),
    "angle_time_constant": (
        0.1,
        float_descriptor("s, first-order lag of module tilt and twist", 1e-4, 10.0),
    ),
    "thrust_rate_limit": (
        0.0,
        float_descriptor("N/s, largest thrust rate; 0 = no limit", 0.0, 1e6),
    ),
    "angle_rate_limit": (
        0.0,
        float_descriptor("rad/s, largest tilt/twist rate; 0 = no limit", 0.0, 1e4),
    ),
    # plausible ranges (modquad_sim.sensors.MAX_*): not flight-locked, the world may be noisy
    "position_noise_std": (
        DEFAULT_POSITION_STD,
        float_descriptor(
            "m, std of /odom position noise per axis (at most an uncorrected GNSS fix)",
            0.0,
            MAX_POSITION_STD,
            False,
        ),
    ),
    "velocity_noise_std": (
        DEFAULT_VELOCITY_STD,
        float_descriptor(
            "m/s, std of /odom velocity noise per axis", 0.0, MAX_VELOCITY_STD, False
        ),
    ),
    "attitude_noise_std": (
        DEFAULT_ATTITUDE_STD,
        float_descriptor(
            "rad, std of /odom attitude noise per axis (at most 5.7 deg)",
            0.0,
            MAX_ATTITUDE_STD,
            False,
        ),
    ),
    "rate_noise_std": (
        DEFAULT_RATE_STD,
        float_descriptor("rad/s, std of /odom body-rate noise per axis", 0.0, MAX_RATE_STD, False),
    ),
    "command_timeout": (
        0.5,
        float_descriptor(
            "s of sim time; an older command's thrust decays to zero", 1e-3, 3600.0, False
        ),
    ),
    "future_stamp_tolerance": (
        DEFAULT_FUTURE_STAMP_TOLERANCE,
        float_descriptor(
            "s; a /module_commands stamped later than sim time + this is rejected",
            *FUTURE_STAMP_TOLERANCE_RANGE,
            False,
        ),
    ),
    "max_speed": (
        200.0,
        float_descriptor("m/s; a faster state stops the run as diverged", 1.0, 1e5),
    ),
    "max_rate": (
        200.0,
        float_descriptor("rad/s; faster body rates stop the run as diverged", 1.0, 1e5),
    ),
    "initial_position": (
        [0.0, 0.0, 0.0],
        ParameterDescriptor(
            description="m, world [x, y, z >= 0]: start and reset position, at rest, level",
            read_only=True,
        ),
    ),
    "initial_yaw": (0.0, float_descriptor("rad, start and reset yaw", -math.pi, math.pi)),
    "marker_rate": (
        10.0,
        float_descriptor("Hz of sim time for /structure_markers; 0 = off", 0.0, 1000.0),
    ),
    "marker_scale": (0.01, float_descriptor("m of thrust arrow per N", 0.0, 1.0)),
    "lockstep_resend_period": (
        0.5,
        float_descriptor(
            "s (wall) between re-sends of /odom t_k awaiting its command", 0.01, 60.0
        ),
    ),
    "world_frame": (
        "world",
        ParameterDescriptor(description="frame of poses and markers", read_only=True),
    ),
    "structure_frame": (
        "structure",
        ParameterDescriptor(description="child frame of /odom (twist frame)", read_only=True),
    ),
    # Faults and disturbances (scripted runs; run-time faults: the ~/inject_fault service)
    "faults": (
        [""],
        _read_only(
            'module faults "id:time:kind[:factor]", time s after the flight start, kind dead | '
            'weak (factor in [0, 1)) | stuck; [""] = none'
        ),
    ),
    "wind_force": ([0.0, 0.0, 0.0], _read_only("N, world [x, y, z]: constant external force")),
    "wind_torque": (
        [0.0, 0.0, 0.0],
        _read_only("N m, structure [x, y, z]: constant external torque about the mass centre"),
    ),
    "gust_force_std": (
        [0.0, 0.0, 0.0],
        _read_only("N, world [x, y, z] >= 0: std of the Gauss-Markov gust force"),
    ),
    "gust_torque_std": (
        [0.0, 0.0, 0.0],
        _read_only("N m, structure [x, y, z] >= 0: std of the gust torque"),
    ),
    "gust_time_constant": (
        DEFAULT_GUST_TIME_CONSTANT,
        float_descriptor("s, correlation time of the gusts", 1e-3, 1e4),
    ),
    "gust_sample_period": (
        DEFAULT_GUST_SAMPLE_PERIOD,
        float_descriptor(
            "s, gust sample-and-hold period; a multiple of the physics step", 1e-5, 10.0
        ),
    ),
    "gust_seed": (
        0,
        describe(
            "seed of the gust generator (separate from the noise seed)",
            int_range=(0, 2**31 - 1),
            read_only=True,
        ),
    ),
    "payload_mass": (
        0.0,
        float_descriptor(
            "kg, payload fixed at the mass centre at payload_time; 0 = none", 0.0, 1e4
        ),
    ),
    "payload_inertia": (
        [0.0, 0.0, 0.0],
        _read_only("kg m^2 >= 0, payload principal moments about its centre (structure axes)"),
    ),
    "payload_time": (
        0.0,
        float_descriptor("s after the flight start when the payload is attached", 0.0, 1e6),
    ),
}

#: Parameters that are 3-vectors, and whether they must be >= 0 per axis.
VECTOR_PARAMETERS = {
    "wind_force": False,
    "wind_torque": False,
    "gust_force_std": True,
    "gust_torque_std": True,
    "payload_inertia": True,
}


def check_parameter(name: str, value: object) -> str | None:
    """Why ``value`` is not acceptable for parameter ``name`` (None when it is). Ranges are also
    enforced by the descriptors; this adds what they cannot say.
    """
    if name == "time_mode" and value not in TIME_MODES:
        return f"time_mode must be one of {', '.join(TIME_MODES)}, got {value!r}"
    if name == "initial_position":
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else []
        if (
            len(values) != 3
            or not all(math.isfinite(float(v)) for v in values)
            or float(values[2]) < 0.0
        ):
            return f"initial_position must be [x, y, z] finite with z >= 0 m, got {value!r}"
    if name in ("world_frame", "structure_frame") and not str(value).strip():
        return f"{name} must not be empty"
    if name == "faults":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            return 'faults must be a list of strings "id:time:kind[:factor]"'
        try:
            parse_faults(value)
        except FaultError as error:
            return str(error)
    if name in VECTOR_PARAMETERS:
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else []
        try:
            numbers = [float(v) for v in values]
        except (TypeError, ValueError):
            numbers = []
        if len(numbers) != 3 or not all(math.isfinite(v) for v in numbers):
            return f"{name} must be 3 finite numbers [x, y, z], got {value!r}"
        if VECTOR_PARAMETERS[name] and min(numbers) < 0.0:
            return f"{name} must be >= 0 per axis, got {value!r}"
    return None


def disturbances_from(p: dict[str, object]) -> Disturbances:
    """Disturbances of the parameter values (SimSettingsError on a bad combination)."""

    def vector(name: str) -> tuple[float, float, float]:
        return tuple(float(v) for v in p[name])  # type: ignore[union-attr, return-value]

    gust = GustParams(
        vector("gust_force_std"),
        vector("gust_torque_std"),
        float(p["gust_time_constant"]),
        float(p["gust_sample_period"]),
    )
    mass = float(p["payload_mass"])
    payload = None
    if mass > 0.0:
        payload = Payload(mass, vector("payload_inertia"), float(p["payload_time"]))
    return Disturbances(vector("wind_force"), vector("wind_torque"), gust, payload)


@dataclass(frozen=True)
class NodeSettings:
    """Settings of the node derived from its parameters."""

    time_mode: str
    period_ns: int
    config: SimConfig
    seed: int
    gust_seed: int
    marker_every: int  # control periods between marker messages; 0 = never
    marker_scale: float
    resend_period: float
    future_stamp_tolerance_ns: int
    world_frame: str
    structure_frame: str

    @classmethod
    def from_values(cls, p: dict[str, object]) -> NodeSettings:
        control_rate, physics_rate = float(p["control_rate"]), float(p["physics_rate"])
        substeps = physics_substeps(control_rate, physics_rate)
        period_ns = round(1e9 / control_rate)
        if substeps is None:
            raise SimSettingsError(
                f"physics_rate {physics_rate} Hz must be an integer multiple of "
                f"control_rate {control_rate} Hz "
                "that divides the control period in whole nanoseconds"
            )
        config = SimConfig(
            step_ns=period_ns // substeps,
            actuators=ActuatorParams(
                float(p["thrust_time_constant"]),
                float(p["angle_time_constant"]),
                float(p["thrust_rate_limit"]) or None,
                float(p["angle_rate_limit"]) or None,
            ),
            noise=noise_from(p),
            command_timeout=float(p["command_timeout"]),
            max_speed=float(p["max_speed"]),
            max_rate=float(p["max_rate"]),
            initial_position=tuple(
                float(v)
                for v in p["initial_position"]  # type: ignore[union-attr]
            ),
            initial_yaw=float(p["initial_yaw"]),
            faults=parse_faults(p["faults"]),  # type: ignore[arg-type]
            disturbances=disturbances_from(p),
        )
        if config.command_timeout is not None and config.command_timeout * 1e9 <= period_ns:
            raise SimSettingsError(
                f"command_timeout {config.command_timeout} s must exceed the control period"
            )
        marker_rate = float(p["marker_rate"])
        return cls(
            time_mode=str(p["time_mode"]),
            period_ns=period_ns,
            config=config,
            seed=int(p["seed"]),  # type: ignore[arg-type]
            gust_seed=int(p["gust_seed"]),  # type: ignore[arg-type]
            marker_every=max(1, round(control_rate / marker_rate)) if marker_rate > 0 else 0,
            marker_scale=float(p["marker_scale"]),
            resend_period=float(p["lockstep_resend_period"]),
            future_stamp_tolerance_ns=round(float(p["future_stamp_tolerance"]) * 1e9),
            world_frame=str(p["world_frame"]),
            structure_frame=str(p["structure_frame"]),
        )


def noise_from(p: dict[str, object]) -> NoiseParams:
    """NoiseParams of the parameter values."""
    return NoiseParams(
        float(p["position_noise_std"]),
        float(p["velocity_noise_std"]),
        float(p["attitude_noise_std"]),
        float(p["rate_noise_std"]),
    )


class SimulatorNode(GuardedNode):
    """The simulator's ROS boundary: wiring in ``__init__``, tiny callbacks calling the core."""

    def __init__(self) -> None:
        super().__init__("simulator_node")
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.settings = NodeSettings.from_values(self._values())
        self.rng = np.random.default_rng(self.settings.seed)
        self.gust_rng = np.random.default_rng(self.settings.gust_seed)
        self.sim: Simulator | None = None
        self.structure_id = ""
        self.pending: tuple[str, object] | None = (
            None  # (structure_id, FlightStructure) awaiting reset
        )
        self.commanded = False  # a command was applied since the last load/reset
        self.diverged = False
        self.last_odom: Odometry | None = None
        self.messages = PeriodMessages()  # refilled every period: no per-period allocation
        self.waiting_since = time.monotonic()
        # one line per rejected structure_id per WARN_PERIOD: two different bad structures are
        # both reported, a flood of one is not
        self.structure_warnings = KeyedThrottle(self.get_logger().warning, WARN_PERIOD)

        self.odom_pub = self.create_publisher(Odometry, "odom", 10)
        self.truth_pub = self.create_publisher(Odometry, "ground_truth/odom", 10)
        self.states_pub = self.create_publisher(ModuleStateArray, "module_states", 10)
        # latched like the planner's layout markers on the same topic, so one QoS matches both
        self.marker_pub = self.create_publisher(MarkerArray, "structure_markers", LATCHED_QOS)
        self.clock_pub = self.create_publisher(Clock, "clock", 10)
        self.tf_pub = self.create_publisher(TFMessage, "/tf", 100) if TF_AVAILABLE else None
        self.create_subscription(
            FlightStructureMsg, "flight_structure", self._on_structure, LATCHED_QOS
        )
        self.create_subscription(ModuleCommandArray, "module_commands", self._on_command, 10)
        self.create_service(Trigger, "reset", self._on_reset)
        self.create_service(InjectFault, "~/inject_fault", self._on_inject_fault)
        period = self.settings.period_ns * 1e-9
        if self.settings.time_mode == "realtime":
            self.create_timer(period, self._on_tick)
        else:
            self.create_timer(min(self.settings.resend_period, 0.1), self._on_resend_check)
        self.get_logger().info(
            f"simulator ready: {self.settings.time_mode}, control {1 / period:g} Hz, "
            f"physics {1e9 / self.settings.config.step_ns:g} Hz; waiting for /flight_structure"
        )

    # ------------------------------------------------------------------ parameters
    def _values(self) -> dict[str, object]:
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            reason = check_parameter(parameter.name, parameter.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        # Checks across parameters (e.g. command_timeout must exceed the control period), as at
        # start.
        if all(self.has_parameter(name) for name in PARAMETERS):  # not while declaring
            values = {**self._values(), **{p.name: p.value for p in parameters}}
            try:
                NodeSettings.from_values(values)
            except ModquadError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters: list[Parameter]) -> None:
        values = self._values()
        config = replace(
            self.settings.config,
            noise=noise_from(values),
            command_timeout=float(values["command_timeout"]),
        )
        tolerance_ns = round(float(values["future_stamp_tolerance"]) * 1e9)
        self.settings = replace(
            self.settings, config=config, future_stamp_tolerance_ns=tolerance_ns
        )
        if self.sim is not None:
            self.sim.config = self.settings.config

    # ------------------------------------------------------------------ callbacks
    def _on_structure(self, msg: FlightStructureMsg) -> None:
        if msg.structure_id == self.structure_id or (
            self.pending and msg.structure_id == self.pending[0]
        ):
            return  # latched re-delivery of a structure we already have
        try:
            structure = structure_from_msg(msg)
            # what the physics needs (total mass, J_S) must be finite too: refused here, a latched
            # structure whose total overflows can never stop a load or reset later
            StructureBody.from_structure(structure)
        except ModquadError as error:
            self.structure_warnings(
                msg.structure_id, f"rejected /flight_structure {quote(msg.structure_id)}: {error}"
            )
            return
        if self.sim is not None and self.commanded:
            self.pending = (msg.structure_id, structure)
            self.get_logger().info(
                f"structure {quote(msg.structure_id)} ({structure.n} modules) takes effect on "
                "reset"
            )
            return
        try:
            self._load(msg.structure_id, structure)
        except ModquadError as error:
            self.structure_warnings(
                msg.structure_id,
                f"cannot fly /flight_structure {quote(msg.structure_id)}: {error}",
            )

    def _on_command(self, msg: ModuleCommandArray) -> None:
        sim = self.sim
        if sim is None or self.diverged:
            return
        try:
            command, stamp = command_from_msg(msg, self.structure_id, sim.n)
            # a stamp from the future would keep the command alive past command_timeout
            tolerance_ns = self.settings.future_stamp_tolerance_ns
            check_stamp_not_ahead(stamp, sim.time_ns, tolerance_ns, "sim time")
        except (CommandMismatchError, FutureStampError) as error:
            self.get_logger().warning(
                f"rejected /module_commands: {error}", throttle_duration_sec=WARN_PERIOD
            )
            return
        lockstep = self.settings.time_mode == "lockstep"
        if lockstep and stamp != sim.time_ns:
            return  # a duplicate or an answer to an older /odom: not the step we wait for
        try:
            sim.set_command(command, stamp)
            self.commanded = True
        except CommandError as error:
            # NaN/inf: keep flying the last valid command (in lockstep the step still goes on,
            # so a bad answer cannot stall the run)
            self.get_logger().warning(
                f"rejected /module_commands (holding the last valid command): {error}",
                throttle_duration_sec=WARN_PERIOD,
            )
        if lockstep:
            self._step_and_publish()

    def _on_tick(self) -> None:
        if self.sim is not None and not self.diverged:
            self._step_and_publish()

    def _on_resend_check(self) -> None:
        if (
            self.last_odom is not None
            and not self.diverged
            and time.monotonic() - self.waiting_since >= self.settings.resend_period
        ):
            self.odom_pub.publish(self.last_odom)
            self.waiting_since = time.monotonic()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.sim is None:
            response.success, response.message = (
                False,
                "no structure received yet on /flight_structure",
            )
            return response
        structure_id, structure = (
            self.pending if self.pending else (self.structure_id, self.sim.structure)
        )
        # One period without physics: the reset state gets a stamp of its own, and no answer to
        # an /odom of the old flight can apply to it.
        self.sim.idle(self.settings.period_ns)
        try:
            self._load(structure_id, structure)
        except ModquadError as error:  # checked at receipt already; a reset must answer anyway
            self.pending = None
            response.success = False
            response.message = f"cannot fly structure {quote(structure_id)}: {error}"
            return response
        response.success = True
        response.message = (
            f"reset to the initial pose with structure {quote(structure_id)} "
            f"at t = {self.sim.time:.3f} s"
        )
        return response

    def _on_inject_fault(
        self, request: InjectFault.Request, response: InjectFault.Response
    ) -> InjectFault.Response:
        response.success, response.message = False, ""
        sim = self.sim
        try:
            # Every field is checked (and only quoted, bounded) before the simulator is touched.
            if sim is None:
                raise FaultError("no structure received yet on /flight_structure")
            try:
                check_module_id(request.module_id)
            except ModquadError as error:
                raise FaultError(str(error)) from None
            if request.kind not in FAULT_KINDS:
                kinds = ", ".join(FAULT_KINDS)
                raise FaultError(f"kind must be one of {kinds}, got {quote(request.kind)}")
            flight_time = flight_time_of(request.at_time, sim.flight_start_ns, sim.time_ns)
            factor = float(request.factor) if request.kind == "weak" else 0.0
            fault = ModuleFault(request.module_id, flight_time, request.kind, factor)
            sim.inject_fault(fault)
        except FaultError as error:
            response.message = f"fault rejected: {error}"
            self.get_logger().warning(response.message, throttle_duration_sec=WARN_PERIOD)
            return response
        response.success = True
        strike_ns = sim.flight_start_ns + round(fault.time * 1e9)
        when = "struck" if request.at_time < 0.0 else "scheduled"
        # exact ns in the text: a client can match it with the /module_states stamps
        response.message = (
            f"{fault.kind} fault of module {quote(fault.module_id)} {when} "
            f"at sim time {strike_ns * 1e-9:.9f} s"
        )
        self._log_faults()
        return response

    # ------------------------------------------------------------------ actions
    def _log_faults(self) -> None:
        """Log each fault once, when it strikes."""
        sim = self.sim
        for fault in sim.pop_applied_faults():
            self.get_logger().warning(
                f"module fault: {fault.describe()} after the flight start "
                f"(sim time {sim.time:.3f} s)"
            )

    def _load(self, structure_id: str, structure) -> None:
        if self.sim is None:
            self.sim = Simulator(structure, self.settings.config, self.rng, self.gust_rng)
        else:
            self.sim.load(structure)
        for fault in self.sim.unmatched_faults:
            self.get_logger().warning(
                f"scripted fault {fault.describe()} skipped: "
                f"no module {quote(fault.module_id)} in {quote(structure_id)}"
            )
        self._log_faults()
        self.structure_id, self.pending = structure_id, None
        self.commanded = self.diverged = False
        self.marker_pub.publish(clear_markers_msg(self.settings.world_frame))
        self.get_logger().info(
            f"flying structure {quote(structure_id)} "
            f"({structure.n} modules, {structure.total_mass:.2f} kg)"
        )
        self._publish()

    def _step_and_publish(self) -> None:
        sim = self.sim
        try:
            sim.advance(self.settings.period_ns)
        except SimulationDivergedError as error:
            self.diverged = True
            self.get_logger().error(
                f"simulation stopped at t = {sim.time:.3f} s: {error}; call the reset service"
            )
            return
        self._publish()

    def _publish(self) -> None:
        """Publish the state at sim time t_k: /clock, then what the controller's answer needs --
        /module_states t_k before /odom t_k, so a controller that pairs them by stamp has both as
        soon as /odom arrives -- then the ground truth, TF and markers.
        """
        sim, s, out = self.sim, self.settings, self.messages
        ns = sim.time_ns
        truth = sim.state
        self.clock_pub.publish(clock_msg(ns, out=out.clock))
        self._log_faults()
        self.states_pub.publish(
            module_states_msg(
                truth.actuators,
                sim.available_max_thrusts,
                sim.health,
                ns,
                self.structure_id,
                s.structure_frame,
                out=out.states,
            )
        )
        self.last_odom = odometry_msg(
            sim.measure(), ns, s.world_frame, s.structure_frame, s.config.noise, out=out.odom
        )
        self.odom_pub.publish(self.last_odom)
        self.waiting_since = time.monotonic()
        self.truth_pub.publish(
            odometry_msg(truth.body, ns, s.world_frame, s.structure_frame, out=out.truth)
        )
        if self.tf_pub is not None:
            self.tf_pub.publish(
                TFMessage(
                    transforms=[transform_msg(truth.body, ns, s.world_frame, s.structure_frame)]
                )
            )
        if s.marker_every and (ns // s.period_ns) % s.marker_every == 0:
            body = sim.params.body
            out.markers = thrust_markers_msg(
                truth.body,
                body.positions,
                sim.module_forces(),
                body.max_thrusts,
                ns,
                s.world_frame,
                s.marker_scale,
                out=out.markers,
            )
            self.marker_pub.publish(out.markers)


def main(args: list[str] | None = None) -> int:
    """Spin until SIGINT / SIGTERM (exit 0); exit 2 with the reason on an invalid parameter."""
    return spin_node(SimulatorNode, "simulator_node", args)


if __name__ == "__main__":
    raise SystemExit(main())
