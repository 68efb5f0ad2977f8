"""Module actuator model: first-order lags from commanded to applied (tilt, twist, thrust).

Each module i has an actuator state ``u_i = (alpha_i, beta_i, T_i)``: tilt alpha (rad), twist
beta (rad) and thrust T (N) along its thrust axis. It tracks the command ``c_i`` through

    du/dt = clip((c - u) / tau, -r, r)

with one time constant for the two gimbal angles and one for the thrust, and optional rate
limits r (``None`` = no limit). The angle error ``c - u`` is wrapped to [-pi, pi) so an angle
always turns the short way round; angle states are kept wrapped to [-pi, pi). The thrust
command is saturated to [0, max_thrust_i] before the lag, so the thrust state never leaves that
range either.

Integration: **closed form**. With the command held over a step the lag (with or without the
rate limit) has an exact solution, evaluated by :func:`lag_response` at any times after the
start of the step. The rigid-body RK4 evaluates it at its stage times (0, dt/2, dt), so the body
feels the exact actuator trajectory inside the step and no lag stiffness limits dt.

Arrays: actuator states and commands are float arrays (n, 3) with columns
(tilt rad, twist rad, thrust N), in structure order.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import wrap_angle
from modquad_common.module_model import MODULE_ANGLE_BANDWIDTH

from .errors import SimSettingsError

FloatArray = npt.NDArray[np.float64]

#: Column of each actuator quantity in an (n, 3) actuator array.
TILT, TWIST, THRUST = 0, 1, 2

#: Default thrust time constant, s. A module's thrust is its rotors' speed; the speed time
#: constant of the brushless motors with 10-inch propellers that lift 1-5.5 kg modules is
#: 20-50 ms, so 40 ms.
DEFAULT_THRUST_TIME_CONSTANT = 0.04
#: Default gimbal-angle time constant, s. The gimbal is passive: a module reaches its tilt and
#: twist by rotating itself with its own attitude loop, whose closed-loop bandwidth is about
#: 10 rad/s for this class of quadcopter (modquad_common.module_model.MODULE_ANGLE_BANDWIDTH),
#: so 0.1 s (slower than the thrust, as on a real module).
DEFAULT_ANGLE_TIME_CONSTANT = 1.0 / MODULE_ANGLE_BANDWIDTH


@dataclass(frozen=True)
class ActuatorParams:
    """Time constants and rate limits of the module actuators.

    Attributes
    ----------
    thrust_time_constant : float
        tau_T, s (> 0).
    angle_time_constant : float
        tau_a for tilt and twist, s (> 0).
    thrust_rate_limit : float or None
        Largest |dT/dt|, N/s (> 0), or None for no limit.
    angle_rate_limit : float or None
        Largest |d alpha/dt|, |d beta/dt|, rad/s (> 0), or None for no limit.
    """

    thrust_time_constant: float = DEFAULT_THRUST_TIME_CONSTANT
    angle_time_constant: float = DEFAULT_ANGLE_TIME_CONSTANT
    thrust_rate_limit: float | None = None
    angle_rate_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("thrust_time_constant", "angle_time_constant"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise SimSettingsError(f"{name} must be a finite time > 0 s, got {value}")
        for name in ("thrust_rate_limit", "angle_rate_limit"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise SimSettingsError(
                    f"{name} must be None (no limit) or a finite rate > 0, got {value}"
                )

    @property
    def time_constants(self) -> FloatArray:
        """(3,) time constants per actuator column (tilt, twist, thrust), s."""
        tau_a = self.angle_time_constant
        return np.array([tau_a, tau_a, self.thrust_time_constant])

    @property
    def rate_limits(self) -> FloatArray | None:
        """(3,) rate limits per column (inf where unlimited), or None when no limit is set."""
        if self.thrust_rate_limit is None and self.angle_rate_limit is None:
            return None
        angle = math.inf if self.angle_rate_limit is None else self.angle_rate_limit
        thrust = math.inf if self.thrust_rate_limit is None else self.thrust_rate_limit
        return np.array([angle, angle, thrust])


def saturate_command(command: FloatArray, max_thrusts: FloatArray) -> FloatArray:
    """The command the lags track: thrust clipped to [0, max_thrust_i], angles wrapped.

    ``command`` (n, 3) (tilt rad, twist rad, thrust N); ``max_thrusts`` (n,) N. Returns a new
    array.
    """
    out = np.array(command, dtype=np.float64)
    out[:, :THRUST] = wrap_angle(out[:, :THRUST])
    np.clip(out[:, THRUST], 0.0, max_thrusts, out=out[:, THRUST])
    return out


def command_error(state: FloatArray, command: FloatArray) -> FloatArray:
    """C - u per module (n, 3), the angle columns wrapped to [-pi, pi) (the short way round)."""
    error = command - state
    error[:, :THRUST] = wrap_angle(error[:, :THRUST])
    return error


def lag_response(
    state: FloatArray,
    command: FloatArray,
    times: FloatArray,
    params: ActuatorParams,
    wrap: bool = True,
) -> FloatArray:
    """Exact actuator states at ``times`` after the start of a step with the command held.

    Parameters
    ----------
    state : float array (n, 3)
        Actuator state at the start of the step (tilt rad, twist rad, thrust N).
    command : float array (n, 3)
        Saturated command (see :func:`saturate_command`).
    times : float array (k,)
        Times after the start of the step, s (>= 0).
    params : ActuatorParams
    wrap : bool
        Wrap the angle columns of the result to [-pi, pi); with False they are
        ``command - remaining error`` (continuous in time, for the integrator).

    Returns
    -------
    float array (k, n, 3)
        Actuator states.
    """
    times = np.asarray(times, dtype=np.float64)
    tau = params.time_constants
    error = command_error(state, command)
    limits = params.rate_limits
    t = times[:, None, None]
    if limits is None:
        remaining = error * np.exp(-t / tau)
    else:
        # Rate-limited phase: |e| falls linearly at r until |e| = r tau (time t1), then decays
        # exponentially from r tau; unlimited columns (r = inf) have t1 = 0.
        magnitude = np.abs(error)
        knee = limits * tau
        t1 = np.maximum(magnitude - knee, 0.0) / limits
        start = np.minimum(magnitude, knee)
        with np.errstate(invalid="ignore"):  # inf * 0 in unlimited columns, not selected below
            linear = magnitude - limits * t
        decay = start * np.exp(-np.maximum(t - t1, 0.0) / tau)
        remaining = np.sign(error) * np.where(t < t1, linear, decay)
    result = command - remaining
    if wrap:
        result[..., :THRUST] = wrap_angle(result[..., :THRUST])
    return result
