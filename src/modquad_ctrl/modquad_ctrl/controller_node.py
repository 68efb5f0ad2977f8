"""controller_node: flies the current flight structure along a reference (thin ROS layer).

Subscribes ``/flight_structure`` (reliable + transient local), ``/odom`` (pose world, twist in
the structure frame), ``/module_states`` and, with ``trajectory:=external``, ``/reference``. It
computes on every /odom (not on a timer: DESIGN.md "Time and lockstep") and answers with
``/module_commands`` stamped with that /odom's stamp and the current structure_id, ``/wrench_cmd``
(the desired body wrench, structure frame) and, unless the reference is external, ``/reference``
(the setpoint it flies: the trajectory scaled by the phase blend and the reference governor, on
the take-off climb or the landing profile; with velocity and acceleration). A re-sent /odom
(same stamp) gets the same answer again without stepping the controller.

Flight phases (:mod:`.flight_phases`, README "Flight phases"): on_ground -> takeoff -> flight ->
landing -> landed, derived from /odom and the commanded lift; services ``takeoff`` and ``land``
(std_srvs/Trigger) request them (refused with the reason when the phase cannot take them);
``auto_takeoff`` (default true) requests the take-off at the first /odom (with
``trajectory:=external``, at the first /reference: until then there is nowhere to go). The
phase, whether the structure is airborne, the governor scale and the allocation status are on
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, :mod:`.supervision`).

A new structure is taken at once while the current one has not flown yet (no /odom answered);
otherwise it is held pending and taken when the simulator flies it: on the first valid
``/module_states`` with the new structure_id (arrays of its length, finite values, known health
codes -- a message that would be rejected switches nothing; the simulator switches only at a
``reset``), so controller and simulator never fly different layouts. The reference time is the
/odom stamp minus the stamp of the first /odom of the structure; taking a structure restarts it
and clears the controller's memory. (A ``reset`` that keeps the same structure is not visible
here: the reference time runs on.) With ``trajectory:=external`` the last /reference received is
held; until one arrives the node holds the position of the first /odom, level.

Control law, phases, governor, allocation and kinematics are in the core (:mod:`.controller`);
message conversion in :mod:`.conversions`.

Faults (README "Faults"): every valid ``/module_states`` (modquad_msgs/ModuleStateArray) of the
flown structure gives the module availability of its stamp (health, available max thrust,
applied actuator state). **The answer to /odom t uses the /module_states stamped t** (paired by
stamp, not by arrival order: an /odom whose /module_states has not arrived yet waits for it), so
a fault striking in (t_{k-1}, t_k] is allocated around from the answer to /odom t_k on and a run
is the same whatever order the two messages arrive in. Until the first /module_states of a
structure arrives (a source that publishes none) /odom is answered at once; an /odom whose
/module_states never comes is answered with the newest availability when it is re-sent or a
newer /odom arrives (logged, throttled). (The simulator publishes /module_states t_k just before
/odom t_k, so it usually arrives first and nothing waits.) Each change of the module health is
logged once.

Status: ``~/status`` (std_msgs/String, latched) and ``/diagnostics`` are re-published when the
state changes (phase, allocation status, module health, governor limiting or not, safe action,
failsafe), not when a number does; ``/diagnostics`` also every ``diagnostics_period`` s of the
node's clock. The status line is
``"<allocation status>; <modules>[; <phase>][; <reason>: <safe action> (safe action)][;
failsafe: <reason>]"``, e.g. ``"ok; healthy"``, ``"ok; module m03 dead"``, ``"ok; healthy;
takeoff"``, ``"under_actuated; module m04 dead; ...: thrust cut (safe action)"``. Status log
lines are throttled per text.

Failsafes: an /odom with NaN/inf entries in flight, or no /odom for ``odom_timeout`` s of the
node's clock (checked every control period on a timer of that clock), flies the open-loop
descent of :class:`.safe_actions.BlindDescent` from the last good state; the next good /odom
recovers. Every stamp the node writes is on its clock: run it with ``use_sim_time`` (as
``run_flight.sh`` and the launch file do) so that, in real-time mode, the failsafe's commands
carry the simulator's time and are accepted; in lockstep the simulator waits for each answer by
design, /clock stops with it and the timer never trips.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field, replace
import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from modquad_common.errors import ModquadError
from modquad_common.limits import quote
from modquad_common.module_model import MODULE_ANGLE_BANDWIDTH
from modquad_common.ros.callback_guard import GuardedNode
from modquad_common.ros.messages import module_command_array, time_msg
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.parameters import (
    describe,
    float_array_descriptor,
    float_descriptor,
    range_violation,
)
from modquad_common.ros.qos import LATCHED_QOS
from modquad_common.ros.structure_msgs import structure_from_msg
from modquad_common.ros.throttle import KeyedThrottle, WARN_PERIOD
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
from .allocators import ALLOCATION_METHODS, ALLOCATORS, DEFAULT_ALLOCATION
from .controller import (
    Controller,
    ControlOutput,
    ControlParams,
    FEEDFORWARD_MODELS,
    GAIN_MODES,
    Gains,
    GainsError,
)
from .conversions import (
    diagnostics_msg,
    reference_from_msg,
    reference_msg,
    state_from_odometry,
    wrench_msg,
)
from .fault_tolerant import ModuleAvailability, updated_availability
from .flight_phases import MAX_DESCENT_SPEED, MAX_TOUCHDOWN_SPEED, PhaseSettings
from .flight_safety import locked_change, safety_violation
from .priority import DEFAULT_PRIORITY, Priority, PRIORITY_ORDERS
from .supervision import ERROR, FlightReport, WARN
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


def _allocation_description() -> str:
    """The ``allocation`` parameter's description, from the allocator table."""
    kinds = {True: "|F_i| <= available max thrust", False: "W F = u, clipped at the actuators"}
    methods = ", ".join(f"{name} ({kinds[cls.bounded]})" for name, cls in ALLOCATORS.items())
    return f"allocation method (modquad_ctrl.allocators.ALLOCATORS): {methods}"


_DEFAULT_GAINS = Gains()
_DEFAULT_PHASES = PhaseSettings()
#: s of the node's clock without /odom before the failsafe (20 control periods at 100 Hz).
ODOM_TIMEOUT = 0.2
#: /module_states kept per flight, by stamp, for pairing with /odom (a few periods of slack).
STATES_KEPT = 32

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
            _allocation_description(),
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
        float_array_descriptor(
            "kg m^2, 3 principal moments (x, y, z) of the fixed gains / nominal feed-forward",
            1e-6,
            1e5,
            length=3,
            read_only=False,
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
    # below the simulator's command_timeout (0.5 s): the descent starts before a link-loss
    # thrust decay would
    "odom_timeout": (
        ODOM_TIMEOUT,
        float_descriptor(
            "s of the node's clock without /odom before the open-loop descent failsafe (0 = off)",
            0.0,
            60.0,
        ),
    ),
    "attitude_amplitude": (
        [5.0, 5.0, 10.0],
        float_array_descriptor(
            "deg, roll, pitch, yaw amplitudes of the six_dof attitude sinusoids "
            "(|roll|, |pitch| < 90)",
            -180.0,
            180.0,
            length=3,
        ),
    ),
    "attitude_period": (
        [4.0, 5.0, 6.0],
        float_array_descriptor(
            "s, roll, pitch, yaw periods of the six_dof attitude sinusoids", 0.01, 3600.0, length=3
        ),
    ),
    # the actuator model the flight-locked gains are checked against (modquad_ctrl.flight_safety)
    "module_angle_bandwidth": (
        MODULE_ANGLE_BANDWIDTH,
        float_descriptor(
            "rad/s, closed-loop bandwidth of the modules' own attitude loop (how fast they turn "
            "their thrust); both control loops stay below it / 1.5",
            0.1,
            1000.0,
        ),
    ),
    "auto_takeoff": (
        _DEFAULT_PHASES.auto_takeoff,
        describe(
            "request the take-off at the first /odom (false: wait for the takeoff service)",
            read_only=True,
        ),
    ),
    "ground_height": (
        _DEFAULT_PHASES.ground_height,
        float_descriptor("m, world z of the mass centre resting on the ground", -1e4, 1e4),
    ),
    "descent_speed": (
        _DEFAULT_PHASES.descent_speed,
        float_descriptor("m/s, landing descent speed", 0.01, MAX_DESCENT_SPEED),
    ),
    "touchdown_speed": (
        _DEFAULT_PHASES.touchdown_speed,
        float_descriptor("m/s, landing reference speed at the ground", 0.01, MAX_TOUCHDOWN_SPEED),
    ),
    "reference_governor": (
        True,
        describe(
            "scale the reference so the demanded wrench stays reachable (thrust_limited only)",
            read_only=True,
        ),
    ),
    "diagnostics_period": (
        1.0,
        float_descriptor(
            "s of the node's clock between /diagnostics heartbeats (0 = on change only)",
            0.0,
            3600.0,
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


def phases_from(values: dict[str, object]) -> PhaseSettings:
    """The flight-phase settings of the parameter values (raises FlightPhaseError)."""
    descent = float(values["descent_speed"])  # type: ignore[arg-type]
    touchdown = float(values["touchdown_speed"])  # type: ignore[arg-type]
    return PhaseSettings(
        ground_height=float(values["ground_height"]),  # type: ignore[arg-type]
        descent_speed=descent,
        touchdown_speed=touchdown,
        auto_takeoff=bool(values["auto_takeoff"]),
    )


def attitude_settings(
    values: dict[str, object],
) -> tuple[tuple[float, float, float] | None, tuple[float, float, float] | None]:
    """(amplitudes rad, periods s) of six_dof from the parameters (None for the other
    trajectories, which have no attitude sinusoids); raises ModquadError on a bad value.
    """
    if values["trajectory"] != "six_dof":
        return None, None
    triples = []
    for name in ("attitude_amplitude", "attitude_period"):
        raw = values[name]
        try:
            numbers = tuple(float(v) for v in raw)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            numbers = ()
        if len(numbers) != 3 or not all(math.isfinite(v) for v in numbers):
            raise ModquadError(
                f"{name} must be 3 finite numbers (roll, pitch, yaw), got {quote(raw)}"
            )
        triples.append(numbers)
    roll, pitch, yaw = (math.radians(v) for v in triples[0])
    periods = triples[1]
    return (roll, pitch, yaw), (periods[0], periods[1], periods[2])


#: Array parameters and their lengths (checked element-wise by ``range_violation``).
ARRAY_LENGTHS = {"nominal_inertia": 3, "attitude_amplitude": 3, "attitude_period": 3}


def value_violation(values: dict[str, object]) -> str | None:
    """Why a value breaks its descriptor's range (arrays element-wise and by length), or None."""
    for name, value in values.items():
        if name in PARAMETERS:
            reason = range_violation(name, value, PARAMETERS[name][1], ARRAY_LENGTHS.get(name))
            if reason:
                return reason
    return None


def check_parameters(values: dict[str, object]) -> str | None:
    """Why the parameter values are not acceptable together (None when they are): every value
    in its descriptor's range (arrays element-wise), the choices, the gains, and the gains'
    loop frequencies below the module angle bandwidth (:mod:`.flight_safety`, no structure).
    """
    reason = value_violation(values)
    if reason:
        return reason
    if values["trajectory"] not in TRAJECTORY_CHOICES:
        return (
            f"trajectory must be one of {', '.join(TRAJECTORY_CHOICES)}, "
            f"got {quote(values['trajectory'])}"
        )
    if values["allocation"] not in ALLOCATION_METHODS:
        choices = ", ".join(ALLOCATION_METHODS)
        return f"allocation must be one of {choices}, got {quote(values['allocation'])}"
    if values["allocation_priority"] not in PRIORITY_ORDERS:
        choices = ", ".join(PRIORITY_ORDERS)
        got = quote(values["allocation_priority"])
        return f"allocation_priority must be one of {choices}, got {got}"
    try:
        priority_from(values)
    except ModquadError as error:
        return f"allocation_priority_margin: {error}"
    for name in ("world_frame", "structure_frame"):
        if not str(values[name]).strip():
            return f"{name} must not be empty"
    try:
        gains = gains_from(values)
        phases_from(values)
        amplitudes, periods = attitude_settings(values)
        if amplitudes is not None:
            make_trajectory("six_dof", 1.0, amplitudes, periods)
    except ModquadError as error:
        return str(error)
    bandwidth = float(values["module_angle_bandwidth"])  # type: ignore[arg-type]
    return safety_violation(gains, None, bandwidth)


def _same(a: object, b: object) -> bool:
    """Whether two parameter values are equal (arrays element-wise, list or array.array)."""
    return _comparable(a) == _comparable(b)


def _comparable(value: object) -> object:
    if isinstance(value, str) or not hasattr(value, "__iter__"):
        return value
    return tuple(value)  # type: ignore[call-overload]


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
    #: availability of each /module_states stamp (ns) not yet answered, oldest first
    states: OrderedDict[int, ModuleAvailability] = field(default_factory=OrderedDict)
    newest: ModuleAvailability | None = None  # of the newest /module_states
    paired: bool = False  # a /module_states of this structure was received: pair by stamp
    waiting: Odometry | None = None  # an /odom whose /module_states has not arrived yet
    waiting_for: int | None = None  # stamp (ns) of the /odom being answered
    #: node-clock time (ns) of the last failsafe command (None: tracking)
    blind_ns: int | None = None


class UnsafeGainsError(ModquadError):
    """The node's gains would not fly a received structure safely (:mod:`.flight_safety`)."""


class ControllerNode(GuardedNode):
    """The controller's ROS boundary: wiring in ``__init__``, tiny callbacks calling the core."""

    def __init__(self) -> None:
        super().__init__("controller_node")
        self.flight: Flight | None = None
        self.pending: Flight | None = None  # a newer structure the simulator has not taken yet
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
        self.phases = phases_from(values)
        # an external reference: the take-off waits for the first /reference (somewhere to go)
        self.takeoff_on_reference = values["trajectory"] == "external" and self.phases.auto_takeoff
        if self.takeoff_on_reference:
            self.phases = replace(self.phases, auto_takeoff=False)
        self.governor = bool(values["reference_governor"])
        self.angle_bandwidth = float(values["module_angle_bandwidth"])
        self.period = 1.0 / float(values["control_rate"])
        self.mode = str(values["trajectory"])
        amplitudes, periods = attitude_settings(values)
        self.trajectory = (
            None
            if self.mode == "external"
            else make_trajectory(self.mode, float(values["height"]), amplitudes, periods)
        )
        self.world_frame, self.structure_frame = (
            str(values["world_frame"]),
            str(values["structure_frame"]),
        )
        self.external: Reference | None = None
        self.odom_timeout = float(values["odom_timeout"])
        self.last_odom_time = None  # node clock at the last /odom
        self.failsafe: str | None = None
        self.report: FlightReport | None = None
        self.report_key: tuple[object, ...] | None = None
        self.governor_min = 1.0  # smallest governor factor since the last publication
        # Lines throttled per key (a status flapping between two values every period is logged
        # once per WARN_PERIOD each, not 100 times a second). The throttle only gates: each
        # severity is logged from a call site of its own (rclpy's rule).
        self.gated: list[str] = []
        self.gate = KeyedThrottle(self.gated.append, WARN_PERIOD)

        self.status_pub = self.create_publisher(String, "~/status", LATCHED_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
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
        self.create_subscription(ModuleStateArray, "module_states", self._on_module_states, 10)
        self.create_subscription(Odometry, "odom", self._on_odom, 10)
        self.create_service(Trigger, "takeoff", self._on_takeoff)
        self.create_service(Trigger, "land", self._on_land)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        if self.odom_timeout > 0:
            self.create_timer(self.period, self._check_odom)
        diagnostics_period = float(values["diagnostics_period"])
        if diagnostics_period > 0:
            self.create_timer(diagnostics_period, self._heartbeat)
        self.get_logger().info(
            f"controller ready: trajectory {self.mode}, control {1 / self.period:g} Hz, "
            f"allocation {self.allocation} ({self.priority.order}, margin "
            f"{self.priority.margin:g}), governor {'on' if self.governor else 'off'}, "
            f"gain_mode {self.gains.gain_mode}, feedforward_model {self.gains.feedforward_model}, "
            f"auto_takeoff {str(self.phases.auto_takeoff).lower()}; "
            "waiting for /flight_structure"
        )

    # ------------------------------------------------------------------ parameters
    def _values(self) -> dict[str, object]:
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        values = {
            name: self.get_parameter(name).value for name in PARAMETERS if self.has_parameter(name)
        }
        current = dict(values)
        values.update({p.name: p.value for p in parameters})
        if all(name in values for name in PARAMETERS):
            # a bad value first, then "not now", then what the values do together
            reason = (
                value_violation(values)
                or self._locked(values, current)
                or check_parameters(values)
                or self._flight_safety(values)
            )
            if reason:
                self.get_logger().warning(
                    f"parameter change refused: {reason}", throttle_duration_sec=WARN_PERIOD
                )
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _locked(self, values: dict[str, object], current: dict[str, object]) -> str | None:
        """Why changing ``current`` to ``values`` is refused now: a flight-locked parameter
        while airborne (:func:`.flight_safety.locked_change`), or None.
        """
        changed = [n for n in values if n in current and not _same(values[n], current[n])]
        flight = self.flight
        return locked_change(changed, None if flight is None else flight.controller.phase)

    def _flight_safety(self, values: dict[str, object]) -> str | None:
        """Why the checked ``values`` must not be flown: gains unsafe on a structure the node
        flies or holds pending (:func:`.flight_safety.safety_violation`), or None.
        """
        gains = gains_from(values)
        for known in (self.flight, self.pending):
            if known is not None:
                reason = safety_violation(
                    gains,
                    known.controller.params,
                    float(values["module_angle_bandwidth"]),  # type: ignore[arg-type]
                )
                if reason:
                    return f"{reason} ({known.structure_id[:64]!r})"
        return None

    def _after_set_parameters(self, parameters: list[Parameter]) -> None:
        self.gains = gains_from(self._values())
        for flight in (self.flight, self.pending):
            if flight is not None:
                flight.controller.gains = self.gains

    @property
    def airborne(self) -> bool:
        """Whether the flown structure is held up by the controller (phase takeoff, flight or
        landing): what a flight-locked parameter checks.
        """
        return self.flight is not None and self.flight.controller.airborne

    # ------------------------------------------------------------------ callbacks
    def _warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=WARN_PERIOD)

    def _warn_keyed(self, key: str, text: str) -> None:
        """A warning throttled per ``key`` (several kinds of bad input share this call site)."""
        if self.gate(key, text):
            self.get_logger().warning(self.gated.pop())

    def _on_structure(self, msg: FlightStructureMsg) -> None:
        known = [f.structure_id for f in (self.flight, self.pending) if f is not None]
        if msg.structure_id in known:
            return  # latched re-delivery
        try:
            structure = structure_from_msg(msg)
            check_mass_properties(structure.total_mass, structure.inertia)  # as the dynamics need
            params = ControlParams.from_structure(structure)
            unsafe = safety_violation(self.gains, params, self.angle_bandwidth)
            if unsafe:
                raise UnsafeGainsError(f"unsafe with the controller's gains: {unsafe}")
        except (UnderActuatedError, UnsafeGainsError) as error:
            self.get_logger().error(f"cannot fly structure {msg.structure_id!r}: {error}")
            if self.flight is None or self.flight.start_ns is None:
                self.flight = None  # the simulator takes it at once: stop commanding
            return
        except ModquadError as error:
            self._warn(f"rejected /flight_structure {msg.structure_id!r}: {error}")
            return
        flight = Flight(
            msg.structure_id,
            Controller(
                params,
                self.gains,
                allocation=self.allocation,
                priority=self.priority,
                phases=self.phases,
                governor=self.governor,
            ),
            module_ids=tuple(m.id for m in structure.modules),
        )
        if self.takeoff_on_reference and self.external is not None:
            flight.controller.request_takeoff()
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

    def _availability_of(self, flight: Flight, msg: ModuleStateArray) -> ModuleAvailability | None:
        """The availability ``msg`` gives ``flight``, or None (warned) when the message would be
        rejected: arrays not of the structure's length, non-finite or negative values, unknown
        health codes.
        """
        n = flight.controller.params.n
        arrays = (msg.tilt, msg.twist, msg.thrust, msg.available_max_thrust, msg.health)
        if any(len(a) != n for a in arrays):
            self._warn_keyed(
                "module_states lengths",
                f"rejected /module_states of {msg.structure_id[:64]!r}: {n} modules expected, got "
                f"arrays of {[len(a) for a in arrays]}",
            )
            return None
        actuators = np.column_stack((msg.tilt, msg.twist, msg.thrust))
        try:
            if not np.all(np.isfinite(actuators)):
                raise ModquadError("applied tilt, twist and thrust must be finite")
            # the same object while nothing the allocation uses changed: no re-prepare per cycle
            return updated_availability(
                flight.newest,
                np.asarray(msg.available_max_thrust, dtype=np.float64),
                np.asarray(msg.health, dtype=np.int64),
                actuators,
            )
        except ModquadError as error:
            self._warn_keyed("module_states values", f"rejected /module_states: {error}")
            return None

    def _on_module_states(self, msg: ModuleStateArray) -> None:
        pending = self.pending
        if pending is not None and msg.structure_id == pending.structure_id:
            flight = pending
        elif self.flight is not None and msg.structure_id == self.flight.structure_id:
            flight = self.flight
        else:
            return
        availability = self._availability_of(flight, msg)
        if availability is None:
            return  # a message we reject switches nothing (issue 16 item 8)
        if flight is pending:
            self.flight, self.pending = pending, None
            self.get_logger().info(
                f"controlling structure {msg.structure_id!r} (the simulator took it)"
            )
        stamp = stamp_ns(msg.header.stamp)
        flight.paired, flight.newest = True, availability
        flight.states[stamp] = availability
        while len(flight.states) > STATES_KEPT:
            flight.states.popitem(last=False)
        health = tuple(availability.health.tolist())
        if health != flight.health:
            if flight.health is not None or any(health):
                self.get_logger().warning(
                    f"module health of {flight.structure_id!r}: "
                    f"{availability.describe(flight.module_ids)}"
                )
            flight.health = health
        waiting = flight.waiting
        if waiting is not None and stamp_ns(waiting.header.stamp) == stamp:
            self._answer(flight, waiting)

    def _on_takeoff(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        return self._request(response, "take-off", lambda c: c.request_takeoff())

    def _on_land(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._request(response, "landing", lambda c: c.request_land())

    def _request(self, response: Trigger.Response, what: str, ask) -> Trigger.Response:
        flight = self.flight
        if flight is None:
            response.success, response.message = False, "no flyable /flight_structure yet"
            return response
        reason = ask(flight.controller)
        response.success = reason is None
        phase = flight.controller.phase
        response.message = reason or (
            f"{what} requested for {flight.structure_id[:64]!r} "
            f"(phase {'none yet' if phase is None else phase.value})"
        )
        self.get_logger().info(f"{what} request: {response.message}")
        return response

    def _check_odom(self) -> None:
        """Timer on the node's clock: the open-loop descent when /odom is stale."""
        flight = self.flight
        if flight is None or flight.start_ns is None or self.last_odom_time is None:
            return
        now = self.get_clock().now()
        silent = (now - self.last_odom_time).nanoseconds * 1e-9
        if silent <= self.odom_timeout:
            return
        if not self.failsafe:
            # the reason names the timeout, not the silence: it does not change every period
            self.failsafe = f"no /odom for more than {self.odom_timeout:g} s"
        self._warn(f"stale odometry ({self.failsafe}): flying the open-loop descent")
        output = flight.controller.blind(self._blind_elapsed(flight, now.nanoseconds))
        stamp = now.to_msg()
        self.command_pub.publish(
            module_command_array(output.command, flight.structure_id, stamp, self.structure_frame)
        )
        self.wrench_pub.publish(wrench_msg(output.wrench, stamp, self.structure_frame))
        self._report(flight, output)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            reference = reference_from_msg(msg)
        except ModquadError as error:
            self._warn(f"rejected /reference: {error}")
            return
        first = self.external is None
        self.external = reference
        if first and self.takeoff_on_reference:
            for flight in (self.flight, self.pending):
                if flight is not None:
                    flight.controller.request_takeoff()

    def _on_odom(self, msg: Odometry) -> None:
        flight = self.flight
        if flight is None:
            self._warn("got /odom but no flyable /flight_structure yet")
            return
        stamp = stamp_ns(msg.header.stamp)
        if stamp == flight.last_stamp and flight.last_messages is not None:
            self._publish(flight.last_messages)  # a re-sent /odom: the same answer
            return
        waiting = flight.waiting
        if waiting is not None:
            # its /module_states did not come before this re-send or a newer /odom: answer it
            # with the newest availability rather than never
            self._warn_keyed(
                "unpaired",
                f"no /module_states stamped {stamp_ns(waiting.header.stamp)} ns arrived: "
                "answered with the newest",
            )
            self._answer(flight, waiting)
            if stamp == flight.last_stamp:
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
        if flight.paired and stamp not in flight.states:
            flight.waiting = msg  # answered when /module_states of this stamp arrives
            return
        self._answer(flight, msg)

    # ------------------------------------------------------------------ actions
    def _answer(self, flight: Flight, msg: Odometry) -> None:
        """Step the controller on ``msg`` with the availability of the same stamp (the newest
        when it never came) and publish the answer.
        """
        flight.waiting = None
        stamp = stamp_ns(msg.header.stamp)
        flight.waiting_for = stamp
        availability = flight.states.pop(stamp, None)
        for old in [s for s in flight.states if s < stamp]:
            del flight.states[old]
        controller = flight.controller
        controller.set_availability(availability or flight.newest)
        try:
            state = state_from_odometry(msg)
        except ModquadError as error:
            if flight.start_ns is None:
                self._warn(f"rejected /odom: {error}")
                return
            # in flight: the open-loop descent, answered with this /odom's stamp so a lockstep
            # simulator goes on
            self.failsafe = f"bad /odom ({error})"
            self._warn(f"{self.failsafe}: flying the open-loop descent")
            output = controller.blind(self._blind_elapsed(flight, stamp))
        else:
            try:
                if flight.start_ns is None:
                    flight.start_ns = stamp
                    flight.hold = Hover(tuple(state[0:3].tolist()))
                t = (stamp - flight.start_ns) * 1e-9
                output = controller.step(state, self._reference(flight, t), self._step(flight))
            except ModquadError as error:
                self._warn(f"rejected /odom: {error}")
                return
            flight.blind_ns = None
            if self.failsafe:
                self.get_logger().info(
                    f"good /odom again after the failsafe ({self.failsafe}): tracking resumes"
                )
                self.failsafe = None
        self._report(flight, output)
        reference = output.reference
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

    def _blind_elapsed(self, flight: Flight, now_ns: int) -> float:
        """Time (s) on the node's clock, at ``now_ns``, since the command in force was sent:
        the last failsafe command, else the last tracking one (its /odom's stamp); the
        failsafe's estimate advances over it however late the timer or the /odom is (one
        period when nothing was sent yet). Marks ``now_ns`` as the newest failsafe command.
        """
        since = flight.blind_ns if flight.blind_ns is not None else flight.last_stamp
        flight.blind_ns = now_ns
        if since is None:
            return self.period
        return max(now_ns - since, 0) * 1e-9

    def _step(self, flight: Flight) -> float:
        """The step (s) the controller integrates over: the stamp interval since the last
        answered /odom (in lockstep exactly the control period; in real time longer when an
        /odom was lost), at least one period and at most 10.
        """
        if flight.last_stamp is None or flight.waiting_for is None:
            return self.period
        interval = (flight.waiting_for - flight.last_stamp) * 1e-9
        return min(max(interval, self.period), 10.0 * self.period)

    def _reference(self, flight: Flight, t: float) -> Reference:
        if self.trajectory is not None:
            return self.trajectory.sample(t)
        if self.external is None:
            self._warn("no /reference received yet: holding the first /odom position")
            return flight.hold.sample(t)
        return self.external

    def _report(self, flight: Flight, output: ControlOutput) -> None:
        """Status and /diagnostics of this period, published when the state changed."""
        controller = flight.controller
        availability = controller.availability or ModuleAvailability.healthy(
            controller.params.max_thrusts
        )
        self.governor_min = min(self.governor_min, output.governor_scale)
        report = FlightReport(
            flight.structure_id,
            output.phase,
            output.status,
            availability.describe(flight.module_ids),
            output.reference_scale,
            output.governor_scale,
            self.governor_min,
            output.safe_action,
            controller.allocator.under_actuated_reason,
            self.failsafe,
        )
        self.report = report
        key = report.key()
        if key == self.report_key:
            return
        self.report_key = key
        text = report.status_text
        self.status_pub.publish(String(data=text))
        self._publish_diagnostics()
        if self.gate(f"status {text}", f"status: {text}"):
            line = self.gated.pop()
            if report.level == ERROR:
                self.get_logger().error(line)
            elif report.level == WARN:
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)

    def _publish_diagnostics(self) -> None:
        if self.report is None:
            return
        self.report = replace(self.report, governor_min_scale=self.governor_min)
        stamp = time_msg(self.get_clock().now().nanoseconds)
        self.diagnostics_pub.publish(diagnostics_msg(self.report, stamp))
        self.governor_min = 1.0

    def _heartbeat(self) -> None:
        """Timer on the node's clock: /diagnostics again (the diagnostics convention)."""
        self._publish_diagnostics()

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
