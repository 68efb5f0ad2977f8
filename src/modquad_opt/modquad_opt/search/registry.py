"""The planning methods by name: the one table the planner, its node and ``modquad-plan``
choose from (``method``).

Each entry maps a method name to a loader: given the planner's settings it returns the
optimizer (an :class:`~.optimizer.Optimizer`) and that optimizer's own settings. Loaders import
their optimizer when called, so a broken optional optimizer cannot stop the others from loading.
Adding a method: its optimizer in a module of its own, one entry in :data:`OPTIMIZERS`; the
contract test finds it there.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TYPE_CHECKING

from modquad_common.limits import quote
from modquad_opt.errors import UnknownMethodError

from .optimizer import Optimizer

if TYPE_CHECKING:  # the planner imports this table
    from modquad_opt.planner import PlannerSettings

#: A method's loader: planner settings -> (optimizer, its settings).
OptimizerLoader = Callable[["PlannerSettings"], tuple[Optimizer[Any], object]]


def _default(settings: PlannerSettings) -> tuple[Optimizer[Any], object]:
    from .iterated_local_search import LocalSearchSettings, run_iterated_local_search

    return run_iterated_local_search, LocalSearchSettings(
        hover_constraint=settings.hover_constraint
    )


def _ga_preset(preset: str) -> OptimizerLoader:
    def load(settings: PlannerSettings) -> tuple[Optimizer[Any], object]:
        from .ga import PRESETS, run_ga

        return run_ga, PRESETS[preset]

    return load


def _exhaustive(settings: PlannerSettings) -> tuple[Optimizer[Any], object]:
    from .exhaustive import ExhaustiveSettings, run_exhaustive

    return run_exhaustive, ExhaustiveSettings(hover_constraint=settings.hover_constraint)


def _exact(settings: PlannerSettings) -> tuple[Optimizer[Any], object]:
    from .branch_and_bound import ExactSettings, run_exact

    return run_exact, ExactSettings(hover_constraint=settings.hover_constraint)


#: Every planning method: name -> loader. ``default`` is the iterated local search, ``ga1`` /
#: ``ga2`` the paper's GA presets, ``exhaustive`` the exact enumeration baseline, ``exact`` the
#: certified optimum by branch-and-bound.
OPTIMIZERS: dict[str, OptimizerLoader] = {
    "default": _default,
    "ga1": _ga_preset("ga1"),
    "ga2": _ga_preset("ga2"),
    "exhaustive": _exhaustive,
    "exact": _exact,
}
#: The names, in table order (parameter choices, CLI help).
METHODS = tuple(OPTIMIZERS)


def check_method(method: str) -> None:
    """Raise UnknownMethodError unless ``method`` is one of :data:`METHODS`."""
    if method not in OPTIMIZERS:
        raise UnknownMethodError(
            f"unknown method {quote(method)}; choose one of {', '.join(METHODS)}"
        )


def optimizer_for(settings: PlannerSettings) -> tuple[Optimizer[Any], object]:
    """The optimizer of ``settings.method`` and its settings (raises UnknownMethodError)."""
    check_method(settings.method)
    return OPTIMIZERS[settings.method](settings)


__all__ = ["METHODS", "OPTIMIZERS", "OptimizerLoader", "check_method", "optimizer_for"]
