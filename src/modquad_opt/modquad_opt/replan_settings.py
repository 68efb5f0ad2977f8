"""What a re-plan may be asked for: the re-planner's one method and the fitness terms it has.

A re-plan (``modquad-plan --from``, a ``/plan_structure`` request whose source is not scratch)
runs :func:`modquad_opt.reconfigure.replan.reconfigure`: its method is :data:`REPLAN_METHOD`, and
its fitness has the paper's terms (lambda1, lambda2) but no hover-energy term (lambda3). The entry
points honour what it can do and refuse the rest by name, never drop it: a method other than
:data:`REPLAN_METHOD` (or empty) and a lambda3 other than 0 are refused with
:class:`ReplanSettingsError`, and a successful re-plan says what it used
(:func:`replan_note`).
"""

from __future__ import annotations

from modquad_common.limits import check_lambda, quote

from .errors import SettingsError

#: Method name of a re-plan (the ``method`` of its structure and its structure file).
REPLAN_METHOD = "reconfigure"


class ReplanSettingsError(SettingsError):
    """A re-plan was asked for a method or a fitness term the re-planner does not have."""


def check_replan_method(method: str, what: str = "method") -> None:
    """Refuse any method but "" (the re-planner's) or :data:`REPLAN_METHOD` for a re-plan."""
    if method not in ("", REPLAN_METHOD):
        raise ReplanSettingsError(
            f"{what} {quote(method)} plans from scratch; a re-plan uses the {REPLAN_METHOD!r} "
            f"method (leave {what} empty or {REPLAN_METHOD!r}, or plan from scratch)"
        )


def check_replan_lambda3(lambda3: float, what: str = "lambda3") -> float:
    """A re-plan's lambda3: it must be 0 (the re-planner has no hover-energy term). NaN, inf and
    values out of [0, MAX_LAMBDA] are refused as for any plan; returns 0.0.
    """
    value = check_lambda(lambda3, what, ReplanSettingsError)
    if value != 0.0:
        raise ReplanSettingsError(
            f"{what} is {value:g}, but a re-plan has no hover-energy term: it optimises "
            "-lambda1 cond(D_bar) - lambda2 / sigma_min^2 only; use lambda3 = 0 (or plan from "
            "scratch to weigh the hover energy)"
        )
    return 0.0


def replan_note(lambda1: float, lambda2: float) -> str:
    """What a successful re-plan used, for its answer (service message, CLI summary)."""
    return (
        f"re-planned with method {REPLAN_METHOD}, lambda1 {lambda1:g}, lambda2 {lambda2:g}, "
        "lambda3 0 (the re-planner has no hover-energy term)"
    )
