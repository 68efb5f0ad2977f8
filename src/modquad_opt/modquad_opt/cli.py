"""``modquad-plan``: plan a flight structure from an inventory on the command line.

    modquad-plan INVENTORY [--method default|ga1|ga2|exhaustive|exact] [--seed N]
                 [--lambda1 X --lambda2 Y --lambda3 Z --module-size L] [--time-limit S]
                 [--no-hover-constraint] [--output FILE.json|.yaml] [--plot FILE.png] [--quiet]
                 [--service [--service-name /plan_structure] [--timeout S]]
    modquad-plan NEW_INVENTORY --from CURRENT_PLAN.json [--max-moves K] [--no-pareto] [...]

INVENTORY is a shipped name (five_equal, case1, case2) or a YAML path. Progress (generation, best
fitness) goes to stderr, the summary to stdout. ``--service`` sends the request to a running
planner_node over ROS 2 instead of planning in-process. ``--from`` re-plans from the structure
file of the flying layout (``reconfigure``): the Pareto front of (moves, fitness), the layout of at
most ``--max-moves`` moved modules and its docking sequence, all saved by ``--output`` and drawn
(a strip of the sequence beside the layout) by ``--plot``; the re-planner has one method and no
hover-energy term, so ``--from`` with ``--method`` other than ``reconfigure`` or ``--lambda3``
other than 0 is refused. Exit status: 0 on success, 1 when the input or the plan is rejected
(with a one-line reason), 2 on a usage error, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import math
import os
import sys
import time
from typing import cast, TYPE_CHECKING

import numpy as np

from modquad_common.cli_types import (
    BoundedArgumentParser,
    finite_float,
    float_in,
    int_in,
    seed_int,
)
from modquad_common.errors import ModquadError
from modquad_common.inventory import load_inventory, Module, shipped_inventory_names
from modquad_common.limits import MAX_TIME_LIMIT
from modquad_common.module_model import DEFAULT_MODULE_SIZE
from modquad_opt.model.fitness import DEFAULT_LAMBDA1, DEFAULT_LAMBDA2, DEFAULT_LAMBDA3
from modquad_opt.search.optimizer import Progress, StopReason
from modquad_opt.search.registry import METHODS

from .planner import certified_gap, plan, PlannerSettings, PlanResult
from .replan_settings import (
    check_replan_lambda3,
    check_replan_method,
    REPLAN_METHOD,
    replan_note,
    ReplanSettingsError,
)

if TYPE_CHECKING:
    from modquad_opt.reconfigure.replan import Reconfiguration

PROG = "modquad-plan"


#: ``--timeout``: s to wait for the service answer, in (0, MAX_TIME_LIMIT].
timeout_seconds = float_in(0.0, MAX_TIME_LIMIT, low_open=True, unit="s")
#: ``--max-moves``: an int32 like the service's field (negative = unlimited).
max_moves_int = int_in(-(2**31), 2**31 - 1)


def build_parser() -> argparse.ArgumentParser:
    parser = BoundedArgumentParser(
        prog=PROG,
        description="Plan the docking layout of heterogeneous modular quadcopters (modquad).",
        epilog=f"shipped inventories: {', '.join(shipped_inventory_names()) or 'none found'}",
    )
    parser.add_argument(
        "inventory", help="shipped inventory name or path to an inventory YAML file"
    )
    parser.add_argument(
        "--method",
        default=None,
        help=f"optimizer: {' | '.join(METHODS)} (default: default); with --from only "
        f"{REPLAN_METHOD} (the re-planner's)",
    )
    parser.add_argument(
        "--seed", type=seed_int, default=None, help="RNG seed (default: fresh, reported)"
    )
    parser.add_argument(
        "--lambda1", type=finite_float, default=DEFAULT_LAMBDA1, help="weight of cond(D_bar)"
    )
    parser.add_argument(
        "--lambda2",
        type=finite_float,
        default=DEFAULT_LAMBDA2,
        help="weight of 1/sigma_min(D_bar)^2",
    )
    parser.add_argument(
        "--lambda3",
        type=finite_float,
        default=DEFAULT_LAMBDA3,
        help="weight (1/N^2) of the minimum-norm hover thrust energy; 0 = the paper's fitness; "
        "with --from only 0 (the re-planner has no hover-energy term)",
    )
    parser.add_argument(
        "--module-size", type=finite_float, default=DEFAULT_MODULE_SIZE, help="module size l in m"
    )
    parser.add_argument(
        "--time-limit", type=finite_float, default=0.0, help="s, 0 = none (best so far on expiry)"
    )
    parser.add_argument(
        "--no-hover-constraint",
        action="store_true",
        help="default/exhaustive/exact methods: allow layouts that cannot hover within every "
        "module's max_thrust",
    )
    parser.add_argument("--output", help="write the result to FILE.json or FILE.yaml")
    parser.add_argument("--plot", help="draw the layout and convergence curve to FILE.png")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument(
        "--service", action="store_true", help="plan through a running planner_node (ROS 2)"
    )
    parser.add_argument(
        "--service-name", default="/plan_structure", help="service to call with --service"
    )
    parser.add_argument(
        "--timeout", type=timeout_seconds, default=120.0, help="s to wait for the service answer"
    )
    parser.add_argument(
        "--from",
        dest="from_plan",
        metavar="CURRENT_PLAN",
        help="re-plan from this structure file (.json/.yaml) of the flying layout",
    )
    parser.add_argument(
        "--max-moves",
        type=max_moves_int,
        default=None,
        metavar="K",
        help="with --from: move at most K modules (default: unlimited; negative = unlimited)",
    )
    parser.add_argument(
        "--no-pareto", action="store_true", help="with --from: skip the front beyond K"
    )
    return parser


class _ProgressPrinter:
    """Prints progress lines to stderr, at most a few per second (the last one always)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.last = 0.0

    def __call__(self, progress: Progress) -> None:
        now = time.monotonic()
        if self.quiet or now - self.last < 0.2:
            return
        self.last = now
        bound = ""
        if progress.upper_bound is not None:
            gap = certified_gap(progress.best_fitness, progress.upper_bound, "")
            bound = f"  bound {progress.upper_bound:.6g}  gap {100.0 * gap:.3g} %"
        print(
            f"[{PROG}] generation {progress.generation:4d}  best fitness "
            f"{progress.best_fitness:.6g}{bound}  "
            f"evaluations {progress.evaluations}  {progress.elapsed:.2f} s",
            file=sys.stderr,
            flush=True,
        )


def layout_ascii(cells: np.ndarray) -> str:
    """The layout as text: each module's 1-based number in its cell, y up."""
    cells = np.asarray(cells)
    (x0, y0), (x1, y1) = cells.min(axis=0), cells.max(axis=0)
    width = len(str(cells.shape[0]))
    grid = [[".".rjust(width) for _ in range(x1 - x0 + 1)] for _ in range(y1 - y0 + 1)]
    for index, (x, y) in enumerate(cells):
        grid[y1 - y][x - x0] = str(index + 1).rjust(width)
    return "\n".join(" ".join(row) for row in grid)


def summary(result: PlanResult) -> str:
    s = result.structure
    lines = [
        f"method {result.settings.method}, seed {result.seed}, {s.n} modules, total mass "
        f"{s.total_mass:.3f} kg",
        f"fitness {result.fitness:.6g}  cond(D_bar) {result.condition:.6g}  sigma_min "
        f"{result.sigma_min:.6g}",
        f"hover thrust margin {result.hover_margin:.3f} N (max hover thrust "
        f"{result.hover_thrusts.max():.2f} N)",
        f"{result.evaluations} evaluations, {result.generations} "
        f"{'nodes' if result.settings.method == 'exact' else 'generations'}, "
        f"{result.wall_time:.3f} s, "
        f"stopped by {result.stopped_by}",
        "layout (module numbers, y up):",
        layout_ascii(s.cells),
    ]
    if result.settings.method == "exhaustive" and result.stopped_by != StopReason.COMPLETE:
        lines.insert(
            4, "not every layout was evaluated: this is the best found, not the proven optimum"
        )
    if result.settings.method == "exact":
        if result.stopped_by == StopReason.COMPLETE:
            certificate = "certified optimum (branch-and-bound complete: gap 0)"
        elif not math.isfinite(result.upper_bound):
            certificate = (
                f"no certified gap yet: stopped by {result.stopped_by} before every shape was "
                "bounded"
            )
        else:
            certificate = (
                f"certified gap {100.0 * result.gap:.4g} %: no layout is fitter than "
                f"{result.upper_bound:.6g} (stopped by {result.stopped_by})"
            )
        lines.insert(4, certificate)
    return "\n".join(lines)


def _strip_path(plot_path: str) -> str:
    """``plan.png`` -> ``plan_sequence.png``: the docking-sequence strip beside the layout."""
    root, ext = os.path.splitext(plot_path)
    return f"{root}_sequence{ext or '.png'}"


def _replan(
    args: argparse.Namespace, modules: Sequence[Module], settings: PlannerSettings
) -> tuple[Reconfiguration, PlanResult]:
    """Re-plan in-process from the structure file ``args.from_plan`` (``--from``)."""
    from modquad_opt.reconfigure.replan import reconfigure, ReconfigureSettings
    from modquad_opt.reconfigure.report import plan_result

    from .structure_file import load_structure_file

    if args.service:
        raise ModquadError(
            "--from plans in-process; the service takes the current structure in its request"
        )
    current, _ = load_structure_file(args.from_plan)
    limit = None if args.max_moves is None or args.max_moves < 0 else args.max_moves
    seed = settings.seed
    if seed is None:
        # a SeedSequence made without arguments draws its entropy as one int
        seed = cast(int, np.random.SeedSequence().entropy) % 2**62
    replan_settings = ReconfigureSettings(
        max_moves=limit,
        pareto=not args.no_pareto,
        lambda1=settings.lambda1,
        lambda2=settings.lambda2,
        hover_constraint=settings.hover_constraint,
        time_limit=settings.time_limit,
    )
    if not args.quiet:
        print(
            f"[{PROG}] re-planning {len(modules)} modules from {args.from_plan} ...",
            file=sys.stderr,
            flush=True,
        )
    replan = reconfigure(current, modules, replan_settings, np.random.default_rng(seed))
    return replan, plan_result(replan, settings, seed)


def run_reporting_errors(prog: str, body: Callable[[], int]) -> int:
    """Run a command's ``body`` under the CLIs' error contract: a named error is one line
    ``PROG: error: ...`` and exit 1, Ctrl-C exit 130, a closed stdout exit 1 quietly.
    """
    try:
        return body()
    except ModquadError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # stdout closed early (e.g. piped into head): stop quietly, as coreutils do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)

    def body() -> int:
        if args.from_plan:  # refused, never dropped: the re-planner has one method, no lambda3
            check_replan_method(args.method or "", "--method")
            check_replan_lambda3(args.lambda3, "--lambda3")
        elif args.method == REPLAN_METHOD:
            raise ReplanSettingsError(f"--method {REPLAN_METHOD} re-plans: it needs --from")
        modules = load_inventory(args.inventory)
        settings = PlannerSettings(
            method="default" if args.from_plan or args.method is None else args.method,
            seed=args.seed,
            module_size=args.module_size,
            lambda1=args.lambda1,
            lambda2=args.lambda2,
            lambda3=args.lambda3,
            time_limit=args.time_limit,
            hover_constraint=not args.no_hover_constraint,
        ).validated()
        if args.max_moves is not None and not args.from_plan:
            parser.error("--max-moves needs --from CURRENT_PLAN")
        replan = None
        if args.from_plan:
            replan, result = _replan(args, modules, settings)
        elif args.service:
            from modquad_opt.ros.plan_client import plan_via_service

            result = plan_via_service(modules, settings, args.service_name, args.timeout)
        else:
            result = plan(modules, settings, progress=_ProgressPrinter(args.quiet))
        print(summary(result))
        extra = None
        if replan is not None:
            from modquad_opt.reconfigure.report import (
                reconfiguration_document,
                reconfiguration_summary,
            )

            print(reconfiguration_summary(replan))
            print(replan_note(result.settings.lambda1, result.settings.lambda2))
            extra = {"reconfiguration": reconfiguration_document(replan)}
        if args.output:
            from .structure_file import save_result

            print(f"wrote {save_result(result, args.output, extra)}")
        if args.plot:
            from .plot import plot_result, plot_sequence

            print(f"wrote {plot_result(result, args.plot)}")
            if replan is not None:
                strip = _strip_path(args.plot)
                print(f"wrote {plot_sequence(replan, strip)}")
        return 0

    return run_reporting_errors(PROG, body)


if __name__ == "__main__":
    raise SystemExit(main())
