"""The simulation step (body + module actuators) and a ROS-free simulator with fault handling.

:func:`step` is pure: ``step(state, command, params, steps=1) -> state`` advances a
:class:`SimState` (body state (13,) of :mod:`.dynamics` + actuator state (n, 3) of
:mod:`.actuators`) by ``steps`` physics steps of ``params.dt`` with the command held (thrust
saturated to [0, max_thrust_i]). Within each step the actuators follow their exact lag solution
(closed form, not inside RK4); RK4 evaluates the body wrench at the stage times 0, dt/2 and dt;
the quaternion is renormalised; ground contact is applied (:func:`.dynamics.ground_contact`); a
diverging state (NaN/inf, |v| > max_speed, |omega| > max_rate, |p| > max_distance) raises
:class:`SimulationDivergedError`.

:class:`Simulator` wraps the step with what a node needs and the core can still test: integer
nanosecond sim time, the last valid command with its stamp (NaN/inf or wrongly sized commands
raise :class:`CommandError` and leave it untouched), the command timeout (a step that starts
more than ``command_timeout`` of sim time after the command's stamp holds thrust command 0, so
the thrust decays through its lag as on link loss; angles hold), reset to the initial pose at
rest, and seeded noisy measurements. On divergence it keeps the last good state and raises.
It also applies module faults (:mod:`.faults`): scripted ones of ``SimConfig.faults`` (times
after the flight start, re-armed at every load/reset) and run-time ones of
:meth:`Simulator.inject_fault`; a reset repairs every module. Each fault takes effect at the
first physics step that starts at or after its time (the batch of steps is split there), and
:attr:`Simulator.health` / :attr:`Simulator.available_max_thrusts` say what each module can
give. The external disturbance of ``SimConfig.disturbances`` (:mod:`.disturbances`: wind, gust
samples held over their period, the payload step) enters the body constants the same way: the
batch of steps is split at each gust sample and at the payload time. The pure :func:`step`
knows neither faults nor disturbances.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np
import numpy.typing as npt

from modquad_common.body_state import make_state
from modquad_common.geometry import GRAVITY, module_forces, wrap_angle, yaw_quaternion
from modquad_common.health import Health
from modquad_common.limits import quote
from modquad_common.structure import FlightStructure

from .actuators import ActuatorParams, command_error, lag_response, saturate_command, THRUST
from .disturbances import DisturbanceProcess, Disturbances
from .dynamics import (
    extended_actuator_rows,
    extended_wrenches,
    from_extended,
    ground_contact,
    RigidBodyConstants,
    rk4_body,
    StructureBody,
    to_extended,
    transposed_to_extended,
)
from .errors import CommandError, SimSettingsError, SimulationDivergedError
from .faults import available_max_thrusts, FaultError, ModuleFault
from .sensors import measure, NoiseParams

FloatArray = npt.NDArray[np.float64]

#: Default physics step, s (1 kHz): 25 steps per thrust time constant, far below RK4's limits.
DEFAULT_DT = 1e-3
#: Divergence limits. A 30-module structure at full thrust accelerates at < 3 g; 200 m/s or
#: 200 rad/s (~32 rev/s) cannot come from a healthy flight and mean the run has blown up.
DEFAULT_MAX_SPEED = 200.0
DEFAULT_MAX_RATE = 200.0
DEFAULT_MAX_DISTANCE = 1.0e5
#: Default command timeout, s of sim time: 50 periods at 100 Hz, well past any scheduling jitter.
DEFAULT_COMMAND_TIMEOUT = 0.5


@dataclass(frozen=True, eq=False)
class SimParams:
    """Everything :func:`step` needs besides the state and the command.

    Attributes
    ----------
    body : StructureBody
    dt : float
        Physics step, s (> 0).
    actuators : ActuatorParams
    gravity : float
        Magnitude of gravity, m/s^2, acting along world -z.
    max_speed, max_rate, max_distance : float
        Divergence limits: |v| m/s, |omega| rad/s, |p| m.
    """

    body: StructureBody
    dt: float = DEFAULT_DT
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    gravity: float = GRAVITY
    max_speed: float = DEFAULT_MAX_SPEED
    max_rate: float = DEFAULT_MAX_RATE
    max_distance: float = DEFAULT_MAX_DISTANCE
    constants: RigidBodyConstants = field(init=False, repr=False)
    extended_time_constants: FloatArray = field(init=False, repr=False)
    limits_squared: tuple[float, float, float] = field(init=False, repr=False)
    _stage_cache: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise SimSettingsError(f"dt must be a finite step > 0 s, got {self.dt}")
        if not (math.isfinite(self.gravity) and self.gravity >= 0.0):
            raise SimSettingsError(f"gravity must be finite and >= 0 m/s^2, got {self.gravity}")
        for name in ("max_speed", "max_rate", "max_distance"):
            if not getattr(self, name) > 0.0:
                raise SimSettingsError(f"{name} must be > 0, got {getattr(self, name)}")
        object.__setattr__(
            self, "constants", RigidBodyConstants.from_body(self.body, self.gravity)
        )
        object.__setattr__(
            self, "limits_squared", (self.max_speed**2, self.max_rate**2, self.max_distance**2)
        )
        # time constant per row of the extended actuator layout (a, b, a + pi/2, b + pi/2, T)
        tau = self.actuators.time_constants[[0, 1, 0, 1, 2]][:, None]
        tau.setflags(write=False)
        object.__setattr__(self, "extended_time_constants", tau)
        object.__setattr__(self, "_stage_cache", {})

    def stage_times(self, steps: int) -> tuple[FloatArray, FloatArray | None]:
        """The RK4 stage times of ``steps`` consecutive steps, s after the first step's start
        (2 steps,) (dt/2 and dt of each step), and the lag's decay factors at them
        (2 steps, 5, 1) per extended row (None with rate limits: no closed form factor).
        Computed once per batch size (the same few sizes recur every control period).
        """
        cached = self._stage_cache.get(steps)
        if cached is None:
            times = self.dt * (np.arange(steps)[:, None] + np.array([0.5, 1.0])).ravel()
            decay = None
            if self.actuators.rate_limits is None:
                decay = np.exp(-times[:, None, None] / self.extended_time_constants)
                decay.setflags(write=False)
            times.setflags(write=False)
            cached = self._stage_cache[steps] = (times, decay)
        return cached


@dataclass(frozen=True, eq=False)
class SimState:
    """Body state (13,) (layout of :mod:`.dynamics`) and actuator state (n, 3) (tilt rad, twist
    rad, thrust N) of :mod:`.actuators`.
    """

    body: FloatArray
    actuators: FloatArray


#: Most steps whose actuator stages are computed in one batch (bounds the temporary arrays).
_BATCH = 1000


def _advance(
    body: list[float],
    extended: FloatArray,
    wrench_start: list[float],
    command: FloatArray,
    command_extended: FloatArray,
    params: SimParams,
    steps: int,
    constants: RigidBodyConstants | None = None,
) -> tuple[list[float], FloatArray, list[float], int, SimulationDivergedError | None]:
    """``steps`` steps with one command held, on the internal representation.

    ``body``: 13 floats; ``extended``: actuator state (5, n) in the extended layout of
    :func:`modquad_sim.dynamics.to_extended`, angles aligned with the command (see
    :func:`align_angles`) so the short-way-round error is a plain difference; ``wrench_start``:
    the body wrench of that actuator state; ``command`` (n, 3) saturated and its extended form;
    ``constants`` those of the body with the external disturbance held over the steps (None =
    ``params.constants``, no disturbance).

    With the command held the actuator trajectory is known in closed form, so the actuator
    states and body wrenches at every RK4 stage time of the whole batch (dt/2 and dt of each
    step; the start wrench of a step is the end wrench of the previous one) come from one set of
    numpy calls; only the 13-float RK4 runs per step.

    Returns the body, actuator state and wrench after the last good step, the number of steps
    done, and the divergence error that stopped the batch early (None when all were done).
    """
    constants = params.constants if constants is None else constants
    dt = params.dt
    max_speed2, max_rate2, max_dist2 = params.limits_squared
    done = 0
    while done < steps:
        batch = min(steps - done, _BATCH)
        times, decay = params.stage_times(batch)
        if decay is not None:
            stages = command_extended - (command_extended - extended) * decay
        else:
            state = from_extended(extended)
            stages = to_extended(lag_response(state, command, times, params.actuators, wrap=False))
        wrenches = extended_wrenches(stages, params.body)
        for k in range(batch):
            end = wrenches[2 * k + 1]
            new_body = rk4_body(body, wrench_start, wrenches[2 * k], end, dt, constants)
            if not new_body[2] > 0.0:  # on or below the ground (or NaN: checked below)
                new_body = ground_contact(new_body, end, constants)
            # _check_divergence's test inline (this loop runs once per physics step); every
            # comparison with NaN is False, so NaN anywhere falls through to the full check
            px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = new_body
            if not (
                vx * vx + vy * vy + vz * vz <= max_speed2
                and wx * wx + wy * wy + wz * wz <= max_rate2
                and px * px + py * py + pz * pz <= max_dist2
                and qw + qx + qy + qz == qw + qx + qy + qz
            ):
                try:
                    _check_divergence(new_body, params)
                except SimulationDivergedError as error:
                    extended = stages[2 * k - 1] if k else extended
                    return body, extended, wrench_start, done + k, error
            body, wrench_start = new_body, end
        extended = stages[-1]
        done += batch
    return body, extended, wrench_start, done, None


def align_angles(actuators: FloatArray, command: FloatArray) -> FloatArray:
    """Actuator states (n, 3) with the angle columns shifted by multiples of 2 pi so that
    ``command - state`` is the wrapped (short way round) error; thrust unchanged. The lag then
    keeps |error| non-increasing, so one alignment per command suffices.
    """
    return command - command_error(actuators, command)


def _aligned_extended(extended: FloatArray, command: FloatArray) -> FloatArray:
    """``to_extended(align_angles(from_extended(extended), command))`` without the transposes:
    the same element-wise operations on the actuator rows (3, n) of the extended layout.
    """
    command_rows = command.T
    error = np.subtract(command_rows, extended_actuator_rows(extended))  # command - state
    error[:THRUST] = wrap_angle(error[:THRUST])
    return transposed_to_extended(np.subtract(command_rows, error, out=error))


def wrapped(actuators: FloatArray) -> FloatArray:
    """A copy of actuator states (n, 3) with the angle columns wrapped to [-pi, pi)."""
    out = np.array(actuators, dtype=np.float64)
    out[..., :THRUST] = wrap_angle(out[..., :THRUST])
    return out


def _check_divergence(body: list[float], params: SimParams) -> None:
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = body
    speed2 = vx * vx + vy * vy + vz * vz
    rate2 = wx * wx + wy * wy + wz * wz
    dist2 = px * px + py * py + pz * pz
    q_sum = qw + qx + qy + qz
    max_speed2, max_rate2, max_dist2 = params.limits_squared
    # every comparison with NaN is False, so NaN anywhere falls through to the checks below
    if speed2 <= max_speed2 and rate2 <= max_rate2 and dist2 <= max_dist2 and q_sum == q_sum:
        return
    if not all(math.isfinite(v) for v in body):
        raise SimulationDivergedError(f"the state is no longer finite: {body}")
    if speed2 > max_speed2:
        raise SimulationDivergedError(
            f"speed {math.sqrt(speed2):.3g} m/s exceeds the limit {params.max_speed} m/s"
        )
    if rate2 > max_rate2:
        raise SimulationDivergedError(
            f"body rate {math.sqrt(rate2):.3g} rad/s exceeds the limit {params.max_rate} rad/s"
        )
    raise SimulationDivergedError(
        f"distance {math.sqrt(dist2):.3g} m exceeds the limit {params.max_distance} m"
    )


def step(state: SimState, command: npt.ArrayLike, params: SimParams, steps: int = 1) -> SimState:
    """Advance ``state`` by ``steps`` physics steps of ``params.dt`` with ``command`` (n, 3)
    (tilt rad, twist rad, thrust N) held; the thrust command is saturated to [0, max_thrust_i].
    Raises :class:`SimulationDivergedError` when a new state is not physical.
    """
    command = validate_command(command, params.body.n)
    saturated = saturate_command(command, params.body.max_thrusts)
    command_extended = to_extended(saturated)
    extended = to_extended(align_angles(np.asarray(state.actuators, dtype=np.float64), saturated))
    wrench = extended_wrenches(extended[None], params.body)[0]
    body = np.asarray(state.body, dtype=np.float64).tolist()
    body, extended, wrench, _, error = _advance(
        body, extended, wrench, saturated, command_extended, params, steps
    )
    if error is not None:
        raise error
    return SimState(np.array(body), wrapped(from_extended(extended)))


def validate_command(command: npt.ArrayLike, n: int) -> FloatArray:
    """The command as a float array (n, 3); :class:`CommandError` on a wrong shape or NaN/inf."""
    try:
        array = np.array(command, dtype=np.float64)
    except (TypeError, ValueError):
        raise CommandError(
            "a command must be numbers (n, 3): tilt rad, twist rad, thrust N"
        ) from None
    if array.shape != (n, 3):
        raise CommandError(
            f"a command for {n} modules must have shape ({n}, 3), got {array.shape}"
        )
    if not np.isfinite(array).all():
        bad = sorted({int(i) + 1 for i in np.flatnonzero(~np.all(np.isfinite(array), axis=1))})
        raise CommandError(f"command has NaN/inf entries for module(s) {bad[:8]}")
    return array


def hover_command(structure: FlightStructure, gravity: float = GRAVITY) -> FloatArray:
    """Command (n, 3) that holds the structure level and still: angles 0, T_i = m_i g.

    sum T_i = M g, and the torque sum d_i x (0, 0, m_i g) = g (sum m_i d_i) x z = 0 because the
    d_i are relative to the mass centre.
    """
    command = np.zeros((structure.n, 3))
    command[:, THRUST] = structure.masses * gravity
    return command


@dataclass(frozen=True)
class SimConfig:
    """Settings of a :class:`Simulator` that do not depend on the structure.

    Attributes
    ----------
    step_ns : int
        Physics step, ns (default 1 ms).
    actuators : ActuatorParams
    noise : NoiseParams
    command_timeout : float or None
        Sim-time age, s, past which the last command's thrust is replaced by 0; None = never.
    gravity, max_speed, max_rate, max_distance : float
        As in :class:`SimParams`.
    initial_position : tuple of 3 floats
        Reset position of the mass centre, m, world (z >= 0).
    initial_yaw : float
        Reset yaw, rad (the reset attitude is level).
    faults : tuple of ModuleFault
        Scripted module faults, times in s after the flight start (load or reset); a fault for a
        module id the flown structure lacks is skipped (listed in
        :attr:`Simulator.unmatched_faults`).
    disturbances : Disturbances
        Wind, gusts and payload step (:mod:`.disturbances`); the gust sample period must be a
        multiple of ``step_ns``.
    """

    step_ns: int = 1_000_000
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    command_timeout: float | None = DEFAULT_COMMAND_TIMEOUT
    gravity: float = GRAVITY
    max_speed: float = DEFAULT_MAX_SPEED
    max_rate: float = DEFAULT_MAX_RATE
    max_distance: float = DEFAULT_MAX_DISTANCE
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_yaw: float = 0.0
    faults: tuple[ModuleFault, ...] = ()
    disturbances: Disturbances = field(default_factory=Disturbances)

    def __post_init__(self) -> None:
        if not (isinstance(self.step_ns, (int, np.integer)) and self.step_ns > 0):
            raise SimSettingsError(f"step_ns must be a positive integer, got {self.step_ns!r}")
        if self.command_timeout is not None and not (
            math.isfinite(self.command_timeout) and self.command_timeout > 0
        ):
            raise SimSettingsError(
                f"command_timeout must be None or a time > 0 s, got {self.command_timeout}"
            )
        position = tuple(float(x) for x in self.initial_position)
        if len(position) != 3 or not all(math.isfinite(x) for x in position) or position[2] < 0.0:
            raise SimSettingsError(
                "initial_position must be 3 finite numbers with z >= 0 m, "
                f"got {self.initial_position}"
            )
        if not math.isfinite(self.initial_yaw):
            raise SimSettingsError(f"initial_yaw must be finite, got {self.initial_yaw}")
        object.__setattr__(self, "initial_position", position)
        faults = tuple(self.faults)
        if not all(isinstance(fault, ModuleFault) for fault in faults):
            raise SimSettingsError("faults must be ModuleFault instances (faults.parse_faults)")
        object.__setattr__(self, "faults", faults)
        if not isinstance(self.disturbances, Disturbances):
            raise SimSettingsError("disturbances must be a Disturbances (.disturbances)")
        for disturbance in self.disturbances.items():
            disturbance.check_step(self.step_ns)


class Simulator:
    """A structure in flight with sim time, command handling, faults, disturbances and
    measurements (no ROS).

    Parameters
    ----------
    structure : FlightStructure
    config : SimConfig
    rng : numpy Generator
        Source of the measurement noise.
    gust_rng : numpy Generator or None
        Source of the disturbances' random draws (the gust process); None = a child of ``rng``
        (``rng.spawn(1)[0]``: determined by ``rng``'s seed, and drawing from it leaves the noise
        stream unchanged).
    """

    def __init__(
        self,
        structure: FlightStructure,
        config: SimConfig,
        rng: np.random.Generator,
        gust_rng: np.random.Generator | None = None,
    ) -> None:
        self.config = config
        self.rng = rng
        self.gust_rng = rng.spawn(1)[0] if gust_rng is None else gust_rng
        self.time_ns = 0
        self.load(structure)

    def load(self, structure: FlightStructure) -> None:
        """Fly ``structure`` from the initial pose at rest (sim time keeps running)."""
        body = StructureBody.from_structure(structure)
        cfg = self.config
        self.structure = structure
        self.module_index = {module.id: i for i, module in enumerate(structure.modules)}
        self._structure_params = SimParams(
            body,
            cfg.step_ns * 1e-9,
            cfg.actuators,
            cfg.gravity,
            cfg.max_speed,
            cfg.max_rate,
            cfg.max_distance,
        )
        self.reset()

    def reset(self) -> None:
        """Back to the initial pose at rest: level at ``initial_yaw``, zero velocity and rates,
        actuators and command at zero thrust, no command received, every module repaired, no
        payload, the scripted faults and payload step re-armed from now (the flight start), the
        gust process restarted from its stationary law.
        """
        cfg, n = self.config, self.structure.n
        self.flight_start_ns = self.time_ns
        self.params = self._structure_params
        self._disturbances: list[DisturbanceProcess] = [
            disturbance.start(self.flight_start_ns, self.gust_rng)
            for disturbance in cfg.disturbances.items()
        ]
        self._update_constants()
        self._body = make_state(
            cfg.initial_position, quaternion=yaw_quaternion(cfg.initial_yaw)
        ).tolist()
        self._health = np.full(n, Health.HEALTHY, dtype=np.uint8)
        self._weak_factors = np.ones(n)
        self._frozen = np.zeros((n, 3))
        self._update_limits()
        # (time ns, scheduling order, module index, fault), sorted
        self._pending: list[tuple[int, int, int, ModuleFault]] = []
        self._applied: list[ModuleFault] = []
        self._scheduled_count = 0  # ties between faults at one time strike in scheduling order
        self._raw_command = np.zeros((n, 3))
        self._extended = to_extended(np.zeros((n, 3)))
        self._hold()
        self._wrench = extended_wrenches(self._extended[None], self.params.body)[0]
        self.command_stamp_ns: int | None = None
        unmatched = []
        for fault in cfg.faults:
            if fault.module_id in self.module_index:
                self._schedule(fault)
            else:
                unmatched.append(fault)
        self.unmatched_faults: tuple[ModuleFault, ...] = tuple(unmatched)
        self._apply_due_events()

    def _external_wrench(self) -> FloatArray:
        """Sum (6,) of the disturbances' wrenches now, in list order (zeros when none acts)."""
        total = None
        for process in self._disturbances:
            wrench = process.wrench
            if wrench is not None:
                total = wrench.copy() if total is None else total + wrench
        return np.zeros(6) if total is None else total

    def _update_constants(self) -> None:
        """Body constants with the current external wrench (the disturbances') folded in."""
        wrench = self._external_wrench()
        constants = self.params.constants
        if wrench.any():  # any component non-zero (or NaN)
            fx, fy, fz, tx, ty, tz = wrench.tolist()
            mass = self.params.body.mass
            # built directly (dataclasses.replace walks the fields): this runs at every gust
            # sample, once per control period by default
            constants = RigidBodyConstants(
                constants.mass_inv,
                constants.gravity,
                constants.inertia,
                constants.inertia_inv,
                (fx / mass, fy / mass, fz / mass),
                (tx, ty, tz),
            )
        self._constants = constants

    def _apply_due_events(self) -> None:
        """Apply the disturbance events and faults whose time has come (time <= now)."""
        changed = False
        for process in self._disturbances:
            due = process.next_event_ns
            if due is not None and due <= self.time_ns:
                body = process.apply_due(self.time_ns, self.params.body)
                if body is not self.params.body:
                    # a disturbance keeps positions and max thrusts (a payload): the module
                    # wrench map and the held wrench stay
                    self.params = replace(self.params, body=body)
                changed = True
        if changed:
            self._update_constants()
        self._apply_due_faults()

    def _next_event_ns(self) -> int | None:
        """Sim time, ns, of the next scheduled event (fault or disturbance), or None."""
        following = None
        next_fault = self._pending[0][0] if self._pending else None
        for t in (next_fault, *(process.next_event_ns for process in self._disturbances)):
            if t is not None and (following is None or t < following):
                following = t
        return following

    def _update_limits(self) -> None:
        """Cache what each module can give and which are stuck (they change with faults only;
        the held command is derived from them at every command).
        """
        self._available = available_max_thrusts(
            self.params.body.max_thrusts, self._health, self._weak_factors, self._frozen[:, THRUST]
        )
        self._available.setflags(write=False)
        stuck = np.flatnonzero(self._health == Health.STUCK)
        self._stuck = stuck if stuck.size else None

    def _hold(self) -> None:
        """Derive the held command from the last valid command and the module health: thrust
        saturated to what each module can give, stuck modules frozen. Its idle (timed-out) form
        is derived when a time-out first needs it (:meth:`_idle_command`).
        """
        command = saturate_command(self._raw_command, self._available)
        if self._stuck is not None:
            command[self._stuck] = self._frozen[self._stuck]
        self._command, self._command_extended = command, to_extended(command)
        self._idle: tuple[FloatArray, FloatArray] | None = None

    def _idle_command(self) -> tuple[FloatArray, FloatArray]:
        """The held command with thrust 0 (stuck modules still frozen) and its extended form."""
        if self._idle is None:
            idle = self._command.copy()
            idle[:, THRUST] = 0.0
            if self._stuck is not None:
                idle[self._stuck] = self._frozen[self._stuck]
            self._idle = (idle, to_extended(idle))
        return self._idle

    @property
    def n(self) -> int:
        """Number of modules."""
        return self.structure.n

    @property
    def time(self) -> float:
        """Sim time, s."""
        return self.time_ns * 1e-9

    @property
    def flight_time(self) -> float:
        """Sim time since the flight started (the last load or reset), s."""
        return (self.time_ns - self.flight_start_ns) * 1e-9

    @property
    def actuators(self) -> FloatArray:
        """Actuator state (n, 3) (tilt rad, twist rad, thrust N), angles wrapped to [-pi, pi)."""
        out = from_extended(self._extended)  # a new array: wrapped in place
        out[:, :THRUST] = wrap_angle(out[:, :THRUST])
        return out

    @property
    def state(self) -> SimState:
        """The true state (copies; angles wrapped to [-pi, pi))."""
        return SimState(np.array(self._body), self.actuators)

    @property
    def command(self) -> FloatArray:
        """The command the actuators track (n, 3) (copy): the last valid one, saturated to what
        each module can give, stuck modules at their frozen state.
        """
        return self._command.copy()

    @property
    def mass(self) -> float:
        """Mass of the flying body now (structure + payload once attached), kg."""
        return self.params.body.mass

    @property
    def inertia(self) -> FloatArray:
        """Inertia (3, 3) of the flying body now about its mass centre, structure frame, kg m^2."""
        return self.params.body.inertia.copy()

    @property
    def external_wrench(self) -> FloatArray:
        """External disturbance (6,) acting now: force N (world), torque N m (structure)."""
        return self._external_wrench()

    @property
    def health(self) -> npt.NDArray[np.uint8]:
        """Health code (n,) of each module (:class:`~modquad_common.health.Health` values, a
        copy).
        """
        return self._health.copy()

    @property
    def available_max_thrusts(self) -> FloatArray:
        """Largest thrust (n,) N each module can give now: max_thrust healthy, factor * max_thrust
        weak, 0 dead, the frozen thrust stuck.
        """
        return self._available.copy()

    @property
    def pending_faults(self) -> tuple[ModuleFault, ...]:
        """Faults scheduled and not applied yet, in the order they will strike."""
        return tuple(entry[3] for entry in self._pending)

    def pop_applied_faults(self) -> list[ModuleFault]:
        """The faults applied since the last call, in the order they struck (for logging each
        once).
        """
        applied, self._applied = self._applied, []
        return applied

    def inject_fault(self, fault: ModuleFault) -> None:
        """Schedule ``fault`` (its time in s after the flight start); one that is due now is
        applied at once. Raises :class:`~modquad_sim.faults.FaultError` for a module id not in
        the structure, a time before now, or a module that is dead already.
        """
        index = self.module_index.get(fault.module_id)
        if index is None:
            known = ", ".join(list(self.module_index)[:12])
            raise FaultError(
                f"no module {quote(fault.module_id)} in the flown structure (modules: {known})"
            )
        if self._fault_ns(fault) < self.time_ns - self.config.step_ns // 2:
            raise FaultError(
                f"fault time {fault.time:.6g} s after the flight start is in the past "
                f"(now {self.flight_time:.6g} s)"
            )
        if self._health[index] == Health.DEAD:
            raise FaultError(f"module {quote(fault.module_id)} is dead already")
        self._schedule(fault)
        self._apply_due_faults()

    def _fault_ns(self, fault: ModuleFault) -> int:
        return self.flight_start_ns + round(fault.time * 1e9)

    def _schedule(self, fault: ModuleFault) -> None:
        index = self.module_index[fault.module_id]
        entry = (self._fault_ns(fault), self._scheduled_count, index, fault)
        self._scheduled_count += 1
        self._pending.append(entry)
        self._pending.sort(key=lambda e: (e[0], e[1]))

    def _apply_due_faults(self) -> None:
        """Apply every scheduled fault whose time has come (time <= now)."""
        changed = False
        while self._pending and self._pending[0][0] <= self.time_ns:
            _, _, index, fault = self._pending.pop(0)
            if self._health[index] == Health.DEAD:
                continue  # nothing revives (or changes) a dead module
            state = from_extended(self._extended)
            if fault.kind == "stuck":
                self._frozen[index] = wrapped(state[index : index + 1])[0]
                self._weak_factors[index] = 1.0
            else:
                self._weak_factors[index] = fault.factor if fault.kind == "weak" else 0.0
                cap = fault.factor * self.params.body.max_thrusts[index]
                state[index, THRUST] = min(state[index, THRUST], cap)
            self._health[index] = fault.health
            self._applied.append(fault)
            self._extended = to_extended(state)
            changed = True
        if changed:
            self._update_limits()
            self._hold()
            self._extended = _aligned_extended(self._extended, self._command)
            self._wrench = extended_wrenches(self._extended[None], self.params.body)[0]

    def set_command(self, command: npt.ArrayLike, stamp_ns: int | None = None) -> None:
        """Hold ``command`` (n, 3) (tilt rad, twist rad, thrust N) from now on; ``stamp_ns`` is
        its stamp (sim time, ns; None = now). Raises :class:`CommandError` for a wrong shape or
        NaN/inf entries, and then keeps the previous command.
        """
        self._raw_command = validate_command(command, self.n)
        self._hold()
        self.command_stamp_ns = self.time_ns if stamp_ns is None else int(stamp_ns)
        # shifting angles by 2 pi leaves the wrench unchanged
        self._extended = _aligned_extended(self._extended, self._command)

    def command_timed_out(self) -> bool:
        """True when the held command is older than the timeout (or none was received)."""
        if self.command_stamp_ns is None:
            return True
        timeout = self.config.command_timeout
        # integer ns: 0.5 s must mean exactly 500_000_000 ns, not 0.5000000000000001 s
        return timeout is not None and self.time_ns - self.command_stamp_ns > round(timeout * 1e9)

    def advance(self, duration_ns: int) -> None:
        """Integrate ``duration_ns`` (a multiple of the physics step) of sim time, applying the
        faults that come due on the way. Raises :class:`SimulationDivergedError` (the state is
        then left at the last good step).
        """
        steps, rest = divmod(int(duration_ns), self.config.step_ns)
        if rest or steps < 0:
            raise SimSettingsError(
                f"duration {duration_ns} ns is not a multiple of the step {self.config.step_ns} ns"
            )
        step_ns = self.config.step_ns
        while steps > 0:
            self._apply_due_events()
            if self.command_timed_out():
                (command, extended_command), batch = self._idle_command(), steps
            else:
                command, extended_command, batch = self._command, self._command_extended, steps
                if self.config.command_timeout is not None and self.command_stamp_ns is not None:
                    # steps that start no later than stamp + timeout still hold the command
                    deadline = self.command_stamp_ns + round(self.config.command_timeout * 1e9)
                    batch = min(steps, (deadline - self.time_ns) // step_ns + 1)
            next_event = self._next_event_ns()
            if next_event is not None:
                # the step that starts at or after the event time must see it
                batch = min(batch, -(-(next_event - self.time_ns) // step_ns))
            self._body, self._extended, self._wrench, done, error = _advance(
                self._body,
                self._extended,
                self._wrench,
                command,
                extended_command,
                self.params,
                batch,
                self._constants,
            )
            self.time_ns += done * step_ns
            if error is not None:
                raise error
            steps -= done
        self._apply_due_events()

    def place(self, body: npt.ArrayLike, actuators: npt.ArrayLike) -> None:
        """Put the structure at ``body`` (13,) with actuator state ``actuators`` (n, 3) now,
        holding that actuator state as the command (thrust capped to what each module can
        give), stamped now. For runs that start trimmed on a reference (modquad_bringup's ROS-free
        runner); the flight start, faults and disturbances stay as the last load/reset set them.
        """
        state = np.array(body, dtype=np.float64)
        if state.shape != (13,) or not np.all(np.isfinite(state)):
            raise SimSettingsError(
                f"a body state must be 13 finite numbers, got shape {state.shape}"
            )
        self.set_command(actuators)
        self._body = state.tolist()
        self._extended = to_extended(self._command)
        self._wrench = extended_wrenches(self._extended[None], self.params.body)[0]

    def idle(self, duration_ns: int) -> None:
        """Let sim time pass without physics (the state is frozen): used after a reset in
        lockstep so that the next /odom has a new stamp and no answer to an old one applies.
        """
        if duration_ns < 0:
            raise SimSettingsError(f"duration must be >= 0 ns, got {duration_ns}")
        self.time_ns += int(duration_ns)

    def measure(self) -> FloatArray:
        """A noisy measurement (13,) of the body state (draws from ``rng``)."""
        return measure(self._body, self.config.noise, self.rng)

    def module_forces(self) -> FloatArray:
        """Current module forces (n, 3), N, structure frame."""
        return module_forces(from_extended(self._extended))


__all__ = [
    "SimConfig",
    "SimParams",
    "SimState",
    "Simulator",
    "hover_command",
    "step",
    "validate_command",
]
