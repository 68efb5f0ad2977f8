"""ROS-free closed loop: the modquad_sim simulator core and the controller at the control rate.

Each control period k (t_k = k / control_rate): measure the body (seeded noise of
:mod:`modquad_sim.sensors`), read the module availability (what ``/module_states`` carries: health,
available max thrust, applied actuator state), sample the reference at t_k, compute the command,
and advance the :class:`modquad_sim.simulation.Simulator` (RK4 body, first-order module actuators,
thrust saturation, faults, disturbances) by one period with the command held -- the same sequence
as the lockstep ROS graph. A run may start *trimmed on the reference* (at its pose and velocity
with the actuators already at the controller's command there, :meth:`Simulator.place`).

Module faults (``RunConfig.faults``, :class:`modquad_sim.faults.ModuleFault`, times after the
start) and disturbances (``RunConfig.disturbances``: wind, gusts, payload step) are the
simulator's. The controller sees a fault from the first sample at or after the physics step it
struck in (detection latency here: at most 1 control period, 0 for a fault time on the control
grid).

The controller is the one of the controller node (:class:`modquad_ctrl.controller.Controller`,
with its flight phases and reference governor); ``RunConfig.land_at`` requests a landing at that
time, as the node's ``land`` service does.

Metrics are those of :mod:`modquad_sim.metrics` (shared with the bag inspector), computed on the
true state at the control samples from ``metrics_start`` on; :attr:`RunResult.lift_off_time` and
:attr:`RunResult.touchdown_speed` come from the whole flight.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from modquad_common.body_state import make_state
from modquad_common.errors import ModquadError
from modquad_common.geometry import quaternion_to_rotation
from modquad_common.health import Health
from modquad_common.rates import physics_substeps
from modquad_common.structure import FlightStructure
from modquad_ctrl.allocation import inverse_kinematics
from modquad_ctrl.allocators import ALLOCATION_METHODS, DEFAULT_ALLOCATION
from modquad_ctrl.controller import compute_wrench, Controller, ControlParams, Gains
from modquad_ctrl.fault_tolerant import FaultTolerantAllocator, ModuleAvailability
from modquad_ctrl.flight_phases import PhaseSettings
from modquad_ctrl.priority import DEFAULT_PRIORITY, Priority
from modquad_ctrl.trajectories import Trajectory
from modquad_sim.actuators import ActuatorParams
from modquad_sim.disturbances import Disturbances
from modquad_sim.faults import ModuleFault
from modquad_sim.metrics import thrust_metrics, ThrustMetrics, tracking_metrics, TrackingMetrics
from modquad_sim.sensors import NoiseParams
from modquad_sim.simulation import SimConfig, SimState, Simulator

FloatArray = npt.NDArray[np.float64]

#: N above the available max thrust at which a commanded thrust counts as over the limit.
OVER_LIMIT_TOLERANCE = 1e-6
#: m: lift-off is the true z above its start by this (the take-off metric of issue 15).
LIFT_OFF_HEIGHT = 0.05
#: m: the simulator's ground is z = 0 (the mass centre); within this of it the structure is down.
GROUND_CONTACT = 1e-3
#: No measurement noise (exact state feedback).
NO_NOISE = NoiseParams(0.0, 0.0, 0.0, 0.0)
START_MODES = ("reference", "ground")


class RunSettingsError(ModquadError):
    """A closed-loop run setting is out of its range."""


@dataclass(frozen=True)
class RunConfig:
    """Settings of a closed-loop run.

    Attributes
    ----------
    duration : s of sim time (> 0).
    control_rate : Hz (the shared control.yaml default, 100).
    physics_rate : Hz, an integer multiple of control_rate (default 1000).
    actuators : module actuator lags / rate limits (modquad_sim defaults).
    noise : measurement noise (default: the simulator's defaults; :data:`NO_NOISE` for none).
    gains : controller gains.
    start : "reference" -- at the reference pose, velocity and rates at t = 0 (plus
        ``initial_offset``), actuators at the controller's command there; "ground" -- level at
        rest at the origin with zero thrust, as the simulator node starts.
    initial_offset : (3,) m added to the initial position (a position step for start="reference").
    metrics_start : s; samples before it are left out of the metrics (a take-off or step
        transient).
    allocation : a method of :data:`modquad_ctrl.allocators.ALLOCATORS`: "thrust_limited"
        (default) | "min_norm" (then the simulator clips the thrust).
    priority : what the thrust-limited method keeps first of a demand out of reach
        (:class:`modquad_ctrl.priority.Priority`: order and margin).
    faults : module faults, times in s after the start (module docstring).
    disturbances : wind, gusts and payload step of the simulator core.
    phases : flight-phase thresholds and landing speeds of the controller.
    governor : the controller's reference governor on (bounded allocations only).
    land_at : s; request a landing at this time (None: never).
    """

    duration: float = 10.0
    control_rate: float = 100.0
    physics_rate: float = 1000.0
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    gains: Gains = field(default_factory=Gains)
    start: str = "reference"
    initial_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    metrics_start: float = 0.0
    allocation: str = DEFAULT_ALLOCATION
    faults: tuple[ModuleFault, ...] = ()
    disturbances: Disturbances = field(default_factory=Disturbances)
    priority: Priority = DEFAULT_PRIORITY
    phases: PhaseSettings = field(default_factory=PhaseSettings)
    governor: bool = True
    land_at: float | None = None

    def __post_init__(self) -> None:
        if self.allocation not in ALLOCATION_METHODS:
            choices = ", ".join(ALLOCATION_METHODS)
            raise RunSettingsError(f"allocation must be one of {choices}, got {self.allocation!r}")
        if not isinstance(self.priority, Priority):
            raise RunSettingsError(f"priority must be a Priority, got {self.priority!r}")
        faults = tuple(self.faults)
        if not all(isinstance(fault, ModuleFault) for fault in faults):
            raise RunSettingsError(
                "faults must be ModuleFault instances (modquad_sim.faults.parse_faults)"
            )
        object.__setattr__(self, "faults", faults)
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise RunSettingsError(f"duration must be > 0 s, got {self.duration}")
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise RunSettingsError(f"control_rate must be > 0 Hz, got {self.control_rate}")
        if physics_substeps(self.control_rate, self.physics_rate) is None:
            raise RunSettingsError(
                f"physics_rate {self.physics_rate} Hz must be an integer multiple of "
                f"control_rate {self.control_rate} Hz"
            )
        if self.start not in START_MODES:
            raise RunSettingsError(
                f"start must be one of {', '.join(START_MODES)}, got {self.start!r}"
            )
        offset = tuple(float(v) for v in self.initial_offset)
        if len(offset) != 3 or not all(math.isfinite(v) for v in offset):
            raise RunSettingsError(
                f"initial_offset must be 3 finite numbers (m), got {self.initial_offset}"
            )
        object.__setattr__(self, "initial_offset", offset)
        if self.land_at is not None and not (math.isfinite(self.land_at) and self.land_at >= 0):
            raise RunSettingsError(f"land_at must be a time >= 0 s, got {self.land_at}")
        if not isinstance(self.phases, PhaseSettings):
            raise RunSettingsError(f"phases must be PhaseSettings, got {self.phases!r}")
        if not (math.isfinite(self.metrics_start) and 0 <= self.metrics_start < self.duration):
            raise RunSettingsError(
                f"metrics_start must be in [0, duration) s, got {self.metrics_start}"
            )

    @property
    def period_ns(self) -> int:
        """Control period, ns."""
        return round(1e9 / self.control_rate)

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.physics_rate / self.control_rate)


@dataclass(frozen=True, eq=False)
class RunResult:
    """Sampled closed-loop run (one row per control period k, N rows).

    Attributes
    ----------
    stamps : (N,) int64 ns, t_k.
    states : (N, 13) true body state at t_k (layout of :mod:`modquad_sim.dynamics`).
    measurements : (N, 13) what the controller saw.
    reference_positions : (N, 3) m, world.
    reference_quaternions : (N, 4) (w, x, y, z).
    wrenches : (N, 6) desired wrench, structure frame.
    commands : (N, n, 3) commands sent (tilt rad, twist rad, thrust N).
    actuators : (N, n, 3) actuator state at t_k (applied tilt, twist, thrust).
    tracking : metrics from ``metrics_start`` on.
    thrust : thrust metrics (actual module thrusts) from ``metrics_start`` on.
    statuses : (N,) allocation status values (:class:`~modquad_ctrl.fault_tolerant.FaultStatus`).
    wrench_errors : (N, 6) demanded minus allocated wrench.
    health : (N, n) module health codes at t_k.
    over_limit_samples : samples (from ``metrics_start`` on) with a commanded thrust above the
        module's available max thrust + :data:`OVER_LIMIT_TOLERANCE` (what the simulator then
        clips); ``over_limit`` (N,) says which samples (whole flight).
    phases : (N,) flight phase values (:class:`~modquad_ctrl.flight_phases.FlightPhase`).
    reference_scales : (N,) s, the flown share of the reference (phase blend x governor).
    governor_scales : (N,) the governor's factor g.
    safe_actions : (N,) the controller's safe action of each sample ("" for none).
    """

    stamps: npt.NDArray[np.int64]
    states: FloatArray
    measurements: FloatArray
    reference_positions: FloatArray
    reference_quaternions: FloatArray
    wrenches: FloatArray
    commands: FloatArray
    actuators: FloatArray
    tracking: TrackingMetrics
    thrust: ThrustMetrics
    statuses: tuple[str, ...]
    wrench_errors: FloatArray
    health: npt.NDArray[np.uint8]
    over_limit_samples: int
    over_limit: npt.NDArray[np.bool_]
    phases: tuple[str, ...]
    reference_scales: FloatArray
    governor_scales: FloatArray
    safe_actions: tuple[str, ...]

    @property
    def times(self) -> FloatArray:
        """(N,) s."""
        return (self.stamps * 1e-9).astype(np.float64)

    @property
    def lift_off_time(self) -> float | None:
        """s: the first sample with the true z above its start + :data:`LIFT_OFF_HEIGHT`
        (None if never, and for a flight that starts in the air: no lift-off to time).
        """
        z = self.states[:, 2]
        if z[0] > GROUND_CONTACT:
            return None
        above = np.flatnonzero(z > z[0] + LIFT_OFF_HEIGHT)
        return float(self.times[above[0]]) if above.size else None

    @property
    def touchdown_speed(self) -> float | None:
        """m/s: the true downward speed at the first ground contact of the flight -- after
        lift-off, or from the start for a flight that starts in the air: the larger of the
        samples at and just before the first one with the true z within
        :data:`GROUND_CONTACT` of the ground z = 0 (the impact is between them: at most g dt,
        0.1 m/s at 100 Hz, below the impact speed) -- None if there is none.
        """
        z = self.states[:, 2]
        if z[0] > GROUND_CONTACT:
            first = 0
        else:
            above = np.flatnonzero(z > z[0] + LIFT_OFF_HEIGHT)
            if not above.size:
                return None
            first = int(above[0])
        down = np.flatnonzero(z[first:] <= GROUND_CONTACT)
        if not down.size:
            return None
        k = first + int(down[0])
        return float(max(-self.states[k - 1, 5], -self.states[k, 5], 0.0))


def _initial_state(
    structure: FlightStructure, trajectory: Trajectory, controller: Controller, config: RunConfig
) -> SimState:
    if config.start == "ground":
        body = make_state((0.0, 0.0, 0.0))
        return SimState(body, np.zeros((structure.n, 3)))
    ref = trajectory.sample(0.0)
    body = make_state(
        ref.position + np.array(config.initial_offset),
        ref.velocity,
        ref.quaternion,
        ref.angular_velocity,
    )
    wrench = compute_wrench(body, ref, controller.params, config.gains)
    trim = FaultTolerantAllocator(
        controller.params.allocator.positions,
        structure.max_thrusts,
        config.allocation,
        config.priority,
    )
    up = quaternion_to_rotation(ref.quaternion)[2]  # R^T e_z
    actuators = inverse_kinematics(trim.allocate(wrench, None, up).forces)
    actuators[:, 2] = np.clip(actuators[:, 2], 0.0, structure.max_thrusts)
    return SimState(body, actuators)


def run(
    structure: FlightStructure, trajectory: Trajectory, config: RunConfig, rng: np.random.Generator
) -> RunResult:
    """Fly ``trajectory`` with ``structure`` for ``config.duration`` s of sim time.

    Deterministic for a given ``rng`` seed (measurement noise; gusts draw from a child of it).
    Raises :class:`modquad_sim.errors.SimulationDivergedError` if the flight blows up,
    :class:`~modquad_ctrl.allocation.UnderActuatedError` for a collinear structure and
    :class:`RunSettingsError` for a fault naming a module the structure lacks.
    """
    control = ControlParams.from_structure(structure)
    controller = Controller(
        control,
        config.gains,
        allocation=config.allocation,
        priority=config.priority,
        phases=config.phases,
        governor=config.governor,
    )
    known = {module.id for module in structure.modules}
    unknown = [fault.module_id for fault in config.faults if fault.module_id not in known]
    if unknown:
        raise RunSettingsError(f"faults name modules not in the structure: {', '.join(unknown)}")
    sim_config = SimConfig(
        step_ns=config.period_ns // config.substeps,
        actuators=config.actuators,
        noise=config.noise,
        command_timeout=None,
        faults=config.faults,
        disturbances=config.disturbances,
    )
    sim = Simulator(structure, sim_config, rng)
    start = _initial_state(structure, trajectory, controller, config)
    if config.start == "reference":
        sim.place(start.body, start.actuators)
    period_ns, dt = config.period_ns, config.period_ns * 1e-9
    steps = int(math.floor(config.duration * config.control_rate + 1e-9)) + 1
    n = structure.n
    stamps = np.arange(steps, dtype=np.int64) * period_ns
    states, measured = np.empty((steps, 13)), np.empty((steps, 13))
    ref_p, ref_q, wrenches = np.empty((steps, 3)), np.empty((steps, 4)), np.empty((steps, 6))
    commands, actuators = np.empty((steps, n, 3)), np.empty((steps, n, 3))
    errors, health, over = (
        np.empty((steps, 6)),
        np.empty((steps, n), dtype=np.uint8),
        np.zeros(steps, dtype=bool),
    )
    statuses: list[str] = []
    phases: list[str] = []
    safe_actions: list[str] = []
    scales, governor_scales = np.ones(steps), np.ones(steps)
    land_step = (
        None
        if config.land_at is None
        else int(math.ceil(config.land_at * config.control_rate - 1e-9))
    )
    for k in range(steps):
        if k == land_step:
            controller.request_land()  # refused (ignored) when not airborne, as the service
        reference = trajectory.sample(k * dt)
        truth, available = sim.state, sim.available_max_thrusts
        seen = sim.measure()
        controller.set_availability(
            ModuleAvailability.from_states(available, sim.health, truth.actuators)
        )
        out = controller.step(seen, reference, dt)
        states[k], measured[k], actuators[k] = truth.body, seen, truth.actuators
        ref_p[k], ref_q[k], wrenches[k], commands[k] = (
            reference.position,
            reference.quaternion,
            out.wrench,
            out.command,
        )
        assert out.allocation is not None  # Controller.step always reports its allocation
        errors[k], health[k] = out.allocation.error, sim.health
        driven = sim.health != Health.STUCK  # a stuck module ignores its command
        over[k] = bool(np.any(out.command[driven, 2] > available[driven] + OVER_LIMIT_TOLERANCE))
        statuses.append(out.status.value)
        phases.append("" if out.phase is None else out.phase.value)
        safe_actions.append(out.safe_action or "")
        scales[k], governor_scales[k] = out.reference_scale, out.governor_scale
        if k + 1 < steps:
            sim.set_command(out.command)
            sim.advance(period_ns)
    first = int(math.ceil(config.metrics_start * config.control_rate - 1e-9))
    window = slice(first, None)
    tracking = tracking_metrics(
        stamps[window],
        states[window, 0:3],
        states[window, 6:10],
        stamps[window],
        ref_p[window],
        ref_q[window],
    )
    thrust = thrust_metrics(stamps[window], actuators[window, :, 2], structure.max_thrusts)
    return RunResult(
        stamps,
        states,
        measured,
        ref_p,
        ref_q,
        wrenches,
        commands,
        actuators,
        tracking,
        thrust,
        tuple(statuses),
        errors,
        health,
        int(np.count_nonzero(over[window])),
        over,
        tuple(phases),
        scales,
        governor_scales,
        tuple(safe_actions),
    )


__all__ = [
    "GROUND_CONTACT",
    "LIFT_OFF_HEIGHT",
    "NO_NOISE",
    "OVER_LIMIT_TOLERANCE",
    "RunConfig",
    "RunResult",
    "RunSettingsError",
    "START_MODES",
    "run",
]
