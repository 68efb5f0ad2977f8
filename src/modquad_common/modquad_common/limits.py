"""Plausible ranges of every physical quantity of the shared model, and their checks.

Every entry of the model (inventory and structure files, module and structure messages) and of
modquad_opt (the CLI, the /plan_structure service, the planner parameters) validates against
these named constants, so a value that would
overflow or underflow the fitness maths (a 1e308 kg module, a 5e-324 m module size) is refused
with a named reason before it reaches an optimizer. The ranges are wide on purpose: from a 1 g
micro quadcopter to a 1 t heavy-lift module, and they keep every intermediate of the fitness
(J_S up to ~1e14 kg m^2 for MAX_MODULES modules of MAX_MODULE_MASS at MAX_MODULE_SIZE, the
lambda2 / sigma_min^2 term up to ~1e40) far inside float64.

The module count limit is :data:`modquad_common.inventory.MAX_MODULES`.
"""

from __future__ import annotations

import math
import reprlib

from .errors import ModquadError

#: Module mass, kg: a 1 g micro quadcopter .. a 1 t heavy-lift module.
MIN_MODULE_MASS = 1.0e-3
MAX_MODULE_MASS = 1.0e3
#: Principal moment of inertia of one module about its centre, kg m^2.
MIN_MODULE_INERTIA = 1.0e-9
MAX_MODULE_INERTIA = 1.0e4
#: Max thrust of one module, N. 0 (a passive module) is refused by :func:`check_max_thrust`.
MIN_MAX_THRUST = 1.0e-3
MAX_MAX_THRUST = 1.0e5
#: Side l of a module's docking frame, m.
MIN_MODULE_SIZE = 0.01
MAX_MODULE_SIZE = 10.0
#: Fitness weights lambda1 (dimensionless) and lambda2 (kg^-2 m^-2): each in [0, MAX_LAMBDA].
MAX_LAMBDA = 1.0e6
#: Wall-time budget of one plan, s (0 = none): one day.
MAX_TIME_LIMIT = 86400.0
#: Longest module id, characters.
MAX_MODULE_ID_LENGTH = 64

#: Characters of any user-supplied value quoted in an error message (longer ones are cut).
MAX_QUOTED_CHARS = 60

_SHORT = reprlib.Repr()
_SHORT.maxlevel = 2
_SHORT.maxstring = MAX_QUOTED_CHARS
_SHORT.maxother = MAX_QUOTED_CHARS
_SHORT.maxlong = MAX_QUOTED_CHARS
for _name in ("maxlist", "maxtuple", "maxdict", "maxset", "maxfrozenset", "maxdeque", "maxarray"):
    setattr(_SHORT, _name, 4)


class RangeError(ModquadError):
    """A physical quantity is not a finite number inside its documented plausible range."""


def quote(value: object) -> str:
    """A bounded repr of a user-supplied value for an error message (at most a few times
    :data:`MAX_QUOTED_CHARS` characters, nested containers cut at depth 2, never expanded in
    full -- a YAML alias bomb or a 10^6-digit integer costs nothing here).
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<an integer of {value.bit_length()} bits>"
    if isinstance(value, (bytes, bytearray)) and len(value) > MAX_QUOTED_CHARS:
        return f"<{len(value)} bytes>"
    try:
        text = _SHORT.repr(value)
    except Exception:  # a value whose repr fails must not turn a refusal into a traceback
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= 4 * MAX_QUOTED_CHARS else text[: 4 * MAX_QUOTED_CHARS] + "..."


def as_number(value: object, what: str, error: type[ModquadError] = RangeError) -> float:
    """``value`` as a finite float (bools and non-numbers refused); raises ``error``."""
    if isinstance(value, bool) or isinstance(value, (str, bytes)):
        raise error(f"{what} must be a number, got {quote(value)}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise error(f"{what} must be a finite number, got {quote(value)}") from None
    if not math.isfinite(number):
        raise error(f"{what} must be finite, got {number}")
    return number


def check_range(
    value: object,
    what: str,
    low: float,
    high: float,
    error: type[ModquadError] = RangeError,
    *,
    unit: str = "",
) -> float:
    """``value`` as a float in [low, high]; raises ``error`` naming ``what``, the range and the
    unit (e.g. "module 'm1': mass must be in [0.001, 1000] kg, got 0").
    """
    number = as_number(value, what, error)
    if not low <= number <= high:
        suffix = f" {unit}" if unit else ""
        raise error(f"{what} must be in [{low:g}, {high:g}]{suffix}, got {number:g}")
    return number


def check_mass(value: object, what: str, error: type[ModquadError] = RangeError) -> float:
    """A module mass in [MIN_MODULE_MASS, MAX_MODULE_MASS] kg."""
    return check_range(value, what, MIN_MODULE_MASS, MAX_MODULE_MASS, error, unit="kg")


def check_inertia(value: object, what: str, error: type[ModquadError] = RangeError) -> float:
    """A principal moment in [MIN_MODULE_INERTIA, MAX_MODULE_INERTIA] kg m^2."""
    return check_range(value, what, MIN_MODULE_INERTIA, MAX_MODULE_INERTIA, error, unit="kg m^2")


def check_max_thrust(value: object, what: str, error: type[ModquadError] = RangeError) -> float:
    """A module's max thrust: exactly 0 (a *passive* module: a dead one carried as payload,
    issue 11; see ``fitness``) or in [MIN_MAX_THRUST, MAX_MAX_THRUST] N.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0:
        return 0.0
    return check_range(value, what, MIN_MAX_THRUST, MAX_MAX_THRUST, error, unit="N")


def check_module_size(
    value: object, what: str = "module_size", error: type[ModquadError] = RangeError
) -> float:
    """A module size l in [MIN_MODULE_SIZE, MAX_MODULE_SIZE] m."""
    return check_range(value, what, MIN_MODULE_SIZE, MAX_MODULE_SIZE, error, unit="m")


def check_lambda(value: object, what: str, error: type[ModquadError] = RangeError) -> float:
    """A fitness weight in [0, MAX_LAMBDA]."""
    return check_range(value, what, 0.0, MAX_LAMBDA, error)


def check_time_limit(
    value: object, what: str = "time_limit", error: type[ModquadError] = RangeError
) -> float:
    """A wall-time budget in [0, MAX_TIME_LIMIT] s (0 = none)."""
    return check_range(value, what, 0.0, MAX_TIME_LIMIT, error, unit="s (0 = none)")
