"""Flight-safety of the controller's settings: what the flown structure and its modules allow.

Any process on the DDS domain can set the controller's dynamic parameters (README "Security
model"). The ones that change the flight, :data:`FLIGHT_LOCKED` (the gains and the gain and
feed-forward models), are held to three rules here, whatever their ranges allow:

1. **Bandwidth.** Each loop's closed-loop natural frequency *as realised on the structure* --
   the position loop wp sqrt(M_g / M), the attitude loop wa sqrt(max_k J_g,k / J_k), with
   (M_g, J_g) the gain model (the structure's own M and moments with ``gain_mode`` scaled, so
   wp and wa; ``nominal_mass`` and ``nominal_inertia`` with fixed) -- is at most the module angle
   bandwidth divided by :data:`BANDWIDTH_SEPARATION`. A module turns its thrust with its own
   attitude loop (``MODULE_ANGLE_BANDWIDTH``, 10 rad/s; the simulator's angle lag is its
   inverse), and both loops command forces through it: a loop faster than it drives the
   modules' angles out of phase. The limit is 6.67 rad/s (the default attitude loop is 6).
   Measured with the ROS-free runner (five_equal plus, six_dof, 8 s, seed 0): position and
   attitude loops stay stable up to 15 rad/s; the attitude loop diverges at 20 rad/s, the
   position loop at 50 -- the separation leaves a factor 2.2 to the first divergence.
2. **Gain model.** With ``gain_mode`` fixed, ``nominal_mass`` is within
   :data:`NOMINAL_MODEL_FACTOR` of M and each ``nominal_inertia`` moment within it of the
   structure's moment about that axis (the diagonal of J_S, structure frame): a wrong model
   moves the realised poles by its square root (rule 1 bounds the fast side).
3. **Feed-forward model.** With ``feedforward_model`` nominal the weight is fed forward as
   M_nom g, so |M_nom - M| <= :data:`FEEDFORWARD_MASS_FRACTION` M: the payload fraction the
   default integral limit is designed to carry (``controller.PAYLOAD_FRACTION``); the moments
   are held to rule 2's factor. Measured (runner, five_equal plus, hover at 1 m trimmed, fixed
   gains and nominal feed-forward from the start, seed 0): M_nom = 0.9 M sags 0.22 m and
   recovers to 5 mm in 10 s, 1.1 M rises 0.18 m; 0.8 M sags 0.50 m, 0.5 M falls to the ground.

And **while airborne** (phases takeoff, flight and landing, :attr:`.FlightPhase.airborne`) no
flight-locked parameter changes at all (:func:`locked_change`): a change that passes the rules
still steps the controller mid-flight (a gain-model switch has no continuous path to blend
along, and the rules hold only the end points); land, change, take off again.

Pure functions of :class:`.controller.Gains` and :class:`.controller.ControlParams`; the
controller node calls them before it applies a parameter change and before it takes a structure.
"""

from __future__ import annotations

from collections.abc import Iterable
import dataclasses
import math

import numpy as np

from modquad_common.module_model import MODULE_ANGLE_BANDWIDTH

from .controller import ControlParams, Gains, PAYLOAD_FRACTION
from .flight_phases import FlightPhase

#: Each loop's realised natural frequency is at most the module angle bandwidth / this.
BANDWIDTH_SEPARATION = 1.5
#: With gain_mode fixed (and for the moments of feedforward_model nominal): the nominal mass and
#: each nominal moment within this factor (either way) of the flown structure's.
NOMINAL_MODEL_FACTOR = 2.0
#: With feedforward_model nominal: |nominal_mass - M| at most this fraction of M.
FEEDFORWARD_MASS_FRACTION = PAYLOAD_FRACTION
#: The controller parameters that change the flight (dynamic; refused while airborne): every
#: field of :class:`.controller.Gains` (the gains and the gain and feed-forward models).
FLIGHT_LOCKED = tuple(f.name for f in dataclasses.fields(Gains))


def frequency_limit(angle_bandwidth: float = MODULE_ANGLE_BANDWIDTH) -> float:
    """rad/s: the largest realised loop frequency of rule 1 (module docstring)."""
    return angle_bandwidth / BANDWIDTH_SEPARATION


def structure_moments(params: ControlParams) -> tuple[float, float, float]:
    """(J_xx, J_yy, J_zz) kg m^2: the flown structure's moments about its own axes."""
    jx, jy, jz = (float(v) for v in np.diag(params.inertia))
    return jx, jy, jz


def realised_frequencies(gains: Gains, params: ControlParams | None) -> tuple[float, float]:
    """(position, attitude) closed-loop natural frequencies, rad/s, the gains give on the
    structure ``params`` (None: no structure yet, the gains' own wp and wa).
    """
    wp, wa = gains.position_frequency, gains.attitude_frequency
    if params is None or gains.gain_mode == "scaled":
        return wp, wa
    moments = structure_moments(params)
    ratio = max(g / j for g, j in zip(gains.nominal_inertia, moments, strict=True))
    return wp * math.sqrt(gains.nominal_mass / params.mass), wa * math.sqrt(ratio)


def _factor_violation(name: str, nominal: float, flown: float, factor: float) -> str | None:
    if flown / factor <= nominal <= flown * factor:
        return None
    return (
        f"{name} {nominal:.4g} is not within a factor {factor:g} of the flown structure's "
        f"{flown:.4g}"
    )


def safety_violation(
    gains: Gains,
    params: ControlParams | None,
    angle_bandwidth: float = MODULE_ANGLE_BANDWIDTH,
) -> str | None:
    """Why ``gains`` are unsafe on the structure ``params`` (None: they are safe; ``params``
    None: only the bandwidth of the gains' own frequencies is checked). Rules 1-3 of the module
    docstring; ``angle_bandwidth`` rad/s.
    """
    limit = frequency_limit(angle_bandwidth)
    position, attitude = realised_frequencies(gains, params)
    where = "" if params is None else " on the flown structure"
    for loop, value in (("position", position), ("attitude", attitude)):
        if value > limit:
            return (
                f"the {loop} loop would run at {value:.3g} rad/s{where}, above {limit:.3g} rad/s "
                f"(the module angle bandwidth {angle_bandwidth:g} rad/s / "
                f"{BANDWIDTH_SEPARATION:g})"
            )
    if params is None:
        return None
    models = []
    if gains.gain_mode == "fixed":
        models.append("gain_mode fixed")
    if gains.feedforward_model == "nominal":
        models.append("feedforward_model nominal")
        fraction = abs(gains.nominal_mass - params.mass) / params.mass
        if fraction > FEEDFORWARD_MASS_FRACTION:
            return (
                f"feedforward_model nominal feeds the weight forward with nominal_mass "
                f"{gains.nominal_mass:.4g} kg, {fraction:.0%} off the flown structure's "
                f"{params.mass:.4g} kg (at most {FEEDFORWARD_MASS_FRACTION:.0%})"
            )
    if not models:
        return None
    checks = [("nominal_mass", gains.nominal_mass, params.mass)]
    checks += [
        (f"nominal_inertia[{k}]", g, j)
        for k, (g, j) in enumerate(
            zip(gains.nominal_inertia, structure_moments(params), strict=True)
        )
    ]
    for name, nominal, flown in checks:
        reason = _factor_violation(name, nominal, flown, NOMINAL_MODEL_FACTOR)
        if reason:
            return f"{' and '.join(models)}: {reason}"
    return None


def locked_change(changed: Iterable[str], phase: FlightPhase | None) -> str | None:
    """Why changing the parameters ``changed`` is refused in ``phase`` (None: it is not): a
    flight-locked parameter while airborne.
    """
    locked = [name for name in changed if name in FLIGHT_LOCKED]
    if not locked or phase is None or not phase.airborne:
        return None
    return (
        f"{', '.join(locked)} {'is' if len(locked) == 1 else 'are'} flight-locked: not changed "
        f"while airborne (phase {phase.value}); land first"
    )


__all__ = [
    "BANDWIDTH_SEPARATION",
    "FEEDFORWARD_MASS_FRACTION",
    "FLIGHT_LOCKED",
    "NOMINAL_MODEL_FACTOR",
    "frequency_limit",
    "locked_change",
    "realised_frequencies",
    "safety_violation",
    "structure_moments",
]
