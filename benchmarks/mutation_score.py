"""Mutation score of a module under its covering tests (a habit, not part of CI: too slow).

    source ros2_ws/env.sh
    nice -n 15 python benchmarks/mutation_score.py MODULE [MODULE ...] [--output FILE]
        [--sample N --seed S] [--timeout-factor 3] [--timeout-min 20] [--list]

MODULE is a name of the table ``MODULES`` below (``--list`` prints it), ``all`` every one.
For each module, one at a time:

1. the covering tests of the table run once, unmutated, with a coverage tracer on the module
   that records which test (pytest node id) ran which line; they must pass, and their wall time
   sets the timeout of a mutant run (``--timeout-factor`` x baseline, at least
   ``--timeout-min`` s);
2. the mutants are every single-point change of ``OPERATORS`` (below) to the module's code,
   enumerated in source order (exhaustive; ``--sample N --seed S`` keeps a seeded random N of
   them, the same N for the same source and seed);
3. each mutant is written over the source file (a backup beside it, restored afterwards, also
   on Ctrl-C) and the tests that ran a line of the changed statement run with ``pytest -x``
   (all the covering tests when the statement runs at import or outside a test). A mutant
   whose statement no covering test runs is not run: it survives, reported as "not covered".

Outcome of a mutant: *killed* (a test failed, or collection/import failed), *timeout* (the run
outlived its timeout, and a second run twice as long too: killed, counted apart), *survived*.
Score = (killed + timeout) / mutants.
The report (markdown, on stdout and ``--output``) gives per module the counts, the score and
every survivor as ``file:line``, operator and diff. Runs set LOCALHOST-only DDS discovery and the
caller's ROS_DOMAIN_ID (else one from the PID, as ros2_ws/run_tests.sh); hypothesis runs
derandomized without its example database, so a run is reproducible. Child processes inherit
the niceness: start the script under ``nice`` on a shared machine. A line with the comment
``pragma: no mutate`` is not mutated.

This file is also the pytest plugin of those runs (``-p mutation_score``): it loads the
reproducible hypothesis profile and, in the baseline run, records per-test coverage.
"""

from __future__ import annotations

import argparse
import ast
import bisect
from collections.abc import Collection, Iterator, Sequence
import contextlib
from dataclasses import dataclass, field
import datetime
import difflib
import importlib
import json
import os
from pathlib import Path
import random
import select
import signal
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent

#: Module name -> (source file, covering test paths), relative to the repository root. The
#: covering tests are the unit-test files that exercise the module (not the node tests that
#: start processes: a mutant must not leave nodes behind when its run is killed).
MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "thrust_limited": (
        "src/modquad_ctrl/modquad_ctrl/thrust_limited.py",
        (
            "src/modquad_ctrl/test/test_ctrl_limited.py",
            "src/modquad_ctrl/test/test_ctrl_allocators.py",
            "src/modquad_ctrl/test/test_ctrl_priority.py",
            "src/modquad_ctrl/test/test_ctrl_fault_edges.py",
        ),
    ),
    "fault_tolerant": (
        "src/modquad_ctrl/modquad_ctrl/fault_tolerant.py",
        (
            "src/modquad_ctrl/test/test_ctrl_limited.py",
            "src/modquad_ctrl/test/test_ctrl_allocators.py",
            "src/modquad_ctrl/test/test_ctrl_priority.py",
            "src/modquad_ctrl/test/test_ctrl_fault_edges.py",
            "src/modquad_bringup/test/test_bringup_fault_flights.py",
        ),
    ),
    "priority": (
        "src/modquad_ctrl/modquad_ctrl/priority.py",
        (
            "src/modquad_ctrl/test/test_ctrl_priority.py",
            "src/modquad_ctrl/test/test_ctrl_limited.py",
        ),
    ),
    "dual_solver": (
        "src/modquad_ctrl/modquad_ctrl/dual_solver.py",
        (
            "src/modquad_ctrl/test/test_ctrl_priority.py",
            "src/modquad_ctrl/test/test_ctrl_limited.py",
        ),
    ),
    "reachability": (
        "src/modquad_ctrl/modquad_ctrl/reachability.py",
        ("src/modquad_ctrl/test/test_ctrl_priority.py",),
    ),
    "replan": (
        "src/modquad_opt/modquad_opt/reconfigure/replan.py",
        (
            "src/modquad_opt/test/test_reconfigure.py",
            "src/modquad_opt/test/test_reconfigure_report.py",
            "src/modquad_opt/test/test_reconfigure_oracle.py",
        ),
    ),
    "docking": (
        "src/modquad_opt/modquad_opt/reconfigure/docking.py",
        (
            "src/modquad_opt/test/test_reconfigure.py",
            "src/modquad_opt/test/test_collinear_passive.py",
            "src/modquad_opt/test/test_reconfigure_oracle.py",
        ),
    ),
    "bag_recovery": (
        "src/modquad_sim/modquad_sim/bag_recovery.py",
        (
            "src/modquad_sim/test/test_sim_bag_recovery.py",
            "src/modquad_sim/test/test_sim_bag_recovery_edges.py",
            "src/modquad_sim/test/test_sim_bag_damage.py",
        ),
    ),
    "limits": (
        "src/modquad_common/modquad_common/limits.py",
        (
            "src/modquad_common/test/test_common_limits.py",
            "src/modquad_opt/test/test_input_limits.py",
            "src/modquad_opt/test/test_inventory.py",
        ),
    ),
    "rank_statistics": (
        "src/modquad_bringup/modquad_bringup/evaluation/rank_statistics.py",
        (
            "src/modquad_bringup/test/test_evaluation_functions.py",
            "src/modquad_bringup/test/test_evaluation_statistics.py",
            "src/modquad_bringup/test/test_evaluation_rank_contract.py",
        ),
    ),
    "flight_metrics": (
        "src/modquad_bringup/modquad_bringup/evaluation/flight_metrics.py",
        (
            "src/modquad_bringup/test/test_evaluation_functions.py",
            "src/modquad_bringup/test/test_evaluation_flight_figures.py",
        ),
    ),
}

#: Operator name -> what it changes (the report names each mutant's operator).
OPERATORS: dict[str, str] = {
    "arith": "a binary arithmetic operator swapped (+ -, * /, // /, % *, ** *), also in +=",
    "drop_term": "the right operand of + or - dropped (a + b -> a)",
    "boundary": "a comparison's boundary moved (< <=, <= <, > >=, >= >)",
    "negate": "a comparison negated (< >=, <= >, > <=, >= <, == !=, is / is not, in / not in)",
    "bool_op": "and <-> or",
    "not_removed": "`not x` -> `x`",
    "neg_removed": "`-x` -> `x`",
    "number": "an int constant n -> n + 1 (1 -> 0), a float x -> x + 1.0 (0.0 -> 1.0)",
    "bool_const": "True <-> False",
    "skip_if": "`if cond:` -> `if False:` (a check skipped)",
    "loop_jump": "break <-> continue",
    "statement_removed": "a call statement, `x += ...` statement or `raise` replaced by `pass`",
}

_ARITH = {
    ast.Add: "-",
    ast.Sub: "+",
    ast.Mult: "/",
    ast.Div: "*",
    ast.FloorDiv: "/",
    ast.Mod: "*",
    ast.Pow: "*",
}
_SYMBOL = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.Pow: "**",
    ast.Lt: "<",
    ast.LtE: "<=",
    ast.Gt: ">",
    ast.GtE: ">=",
    ast.Eq: "==",
    ast.NotEq: "!=",
}
_BOUNDARY = {ast.Lt: "<=", ast.LtE: "<", ast.Gt: ">=", ast.GtE: ">"}
_NEGATE = {
    ast.Lt: ">=",
    ast.LtE: ">",
    ast.Gt: "<=",
    ast.GtE: "<",
    ast.Eq: "!=",
    ast.NotEq: "==",
    ast.Is: "is not",
    ast.IsNot: "is",
    ast.In: "not in",
    ast.NotIn: "in",
}


class MutationError(RuntimeError):
    """The mutation run cannot start or go on (bad table entry, failing baseline, ...)."""


@dataclass(frozen=True)
class Mutant:
    """One single-point change of a source file.

    ``start`` / ``end`` are character offsets into the source text of the replaced span,
    ``line`` its 1-based first line, ``statement_lines`` the lines of the innermost statement
    holding the change (the lines whose coverage selects the tests to run).
    """

    line: int
    start: int
    end: int
    replacement: str
    operator: str
    statement_lines: tuple[int, int]
    in_function: bool

    def apply(self, source: str) -> str:
        """The mutated source text."""
        return source[: self.start] + self.replacement + source[self.end :]

    def diff(self, source: str) -> str:
        """A unified diff (no context lines) of the changed lines."""
        before = source.splitlines(keepends=True)
        after = self.apply(source).splitlines(keepends=True)
        lines = difflib.unified_diff(before, after, n=0, lineterm="")
        return "".join(line if line.endswith("\n") else line + "\n" for line in list(lines)[2:])


@dataclass
class Outcome:
    """What running the covering tests on one mutant gave."""

    mutant: Mutant
    status: str  # killed | timeout | survived | not_covered
    seconds: float
    tests_run: int


@dataclass
class ModuleResult:
    """The mutation run of one module."""

    name: str
    source_path: str
    tests: tuple[str, ...]
    total_mutants: int
    baseline_seconds: float
    timeout_seconds: float
    outcomes: list[Outcome] = field(default_factory=list)
    source: str = ""
    selected: int = 0
    interrupted: bool = False

    def count(self, status: str) -> int:
        return sum(outcome.status == status for outcome in self.outcomes)

    @property
    def score(self) -> float:
        """(killed + timeout) / mutants run or not covered (NaN for no mutant)."""
        if not self.outcomes:
            return float("nan")
        return (self.count("killed") + self.count("timeout")) / len(self.outcomes)


# ----------------------------------------------------------------------------- mutant generation
def _line_offsets(source: str) -> list[int]:
    offsets = [0]
    for line in source.splitlines(keepends=True):
        offsets.append(offsets[-1] + len(line))
    return offsets


class _Collector(ast.NodeVisitor):
    """Walks a module's AST and lists its mutants (in no particular order)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.offsets = _line_offsets(source)
        self.lines = source.splitlines()
        self.mutants: list[Mutant] = []
        self._statements: list[ast.stmt] = []
        self._function_depth = 0

    # --- positions
    def offset(self, line: int, col: int) -> int:
        # ast columns are UTF-8 byte offsets: convert to characters on that line
        text = self.lines[line - 1].encode("utf-8")[:col].decode("utf-8")
        return self.offsets[line - 1] + len(text)

    def span(self, node: ast.AST) -> tuple[int, int]:
        start = self.offset(node.lineno, node.col_offset)  # type: ignore[attr-defined]
        end = self.offset(node.end_lineno, node.end_col_offset)  # type: ignore[attr-defined]
        return start, end

    def add(self, line: int, start: int, end: int, replacement: str, operator: str) -> None:
        if "pragma: no mutate" in self.lines[line - 1]:
            return
        statement = self._statements[-1]
        self.mutants.append(
            Mutant(
                line=line,
                start=start,
                end=end,
                replacement=replacement,
                operator=operator,
                statement_lines=(statement.lineno, statement.end_lineno or statement.lineno),
                in_function=self._function_depth > 0,
            )
        )

    def operator_span(self, left: ast.AST, right: ast.AST, symbol: str) -> tuple[int, int] | None:
        """Offsets of ``symbol`` between two operands (outside comments), if found."""
        gap_start = self.span(left)[1]
        gap_end = self.span(right)[0]
        gap = self.source[gap_start:gap_end]
        index = -1
        while index + 1 < len(gap):
            index += 1
            if gap.startswith("#", index):  # a comment runs to the end of its line
                index = gap.find("\n", index)
                if index < 0:
                    return None
                continue
            if gap.startswith(symbol, index):
                after = gap[index + len(symbol) : index + len(symbol) + 1]
                before = gap[index - 1 : index] if index else ""
                # "*" must not match inside "**", "<" inside "<=", a word inside a longer word
                if symbol[-1] in "*/<>=" and after in ("*", "/", "="):
                    continue
                if symbol[0] in "*/" and before in ("*", "/"):
                    continue
                if symbol[0].isalpha() and (before.isalnum() or after.isalnum()):
                    continue
                return gap_start + index, gap_start + index + len(symbol)
        return None

    # --- traversal
    def visit(self, node: ast.AST) -> None:
        is_statement = isinstance(node, ast.stmt)
        if is_statement:
            self._statements.append(node)  # type: ignore[arg-type]
        try:
            super().visit(node)
        finally:
            if is_statement:
                self._statements.pop()

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        # decorators, defaults run at definition; annotations are never mutated
        for expression in [*node.decorator_list, *node.args.defaults]:
            self.visit(expression)
        for default in node.args.kw_defaults:
            if default is not None:
                self.visit(default)
        self._function_depth += 1
        for statement in node.body:
            self.visit(statement)
        self._function_depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node: ast.Lambda) -> None:
        for default in [*node.args.defaults, *node.args.kw_defaults]:
            if default is not None:
                self.visit(default)
        self._function_depth += 1
        self.visit(node.body)
        self._function_depth -= 1

    def visit_AnnAssign(self, node: ast.AnnAssign) -> None:
        if node.value is not None:
            self.visit(node.value)

    def visit_Expr(self, node: ast.Expr) -> None:
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # a docstring
        if isinstance(node.value, ast.Call):
            start, end = self.span(node)
            self.add(node.lineno, start, end, "pass", "statement_removed")
        self.generic_visit(node)

    def visit_JoinedStr(self, node: ast.JoinedStr) -> None:
        return  # messages: an f-string's parts are not mutated

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        if not _is_exempt_condition(test):
            start, end = self.span(test)
            self.add(test.lineno, start, end, "False", "skip_if")
            self.generic_visit(node)

    def visit_Raise(self, node: ast.Raise) -> None:
        start, end = self.span(node)
        self.add(node.lineno, start, end, "pass", "statement_removed")
        self.generic_visit(node)

    def visit_Break(self, node: ast.Break) -> None:
        start, end = self.span(node)
        self.add(node.lineno, start, end, "continue", "loop_jump")

    def visit_Continue(self, node: ast.Continue) -> None:
        start, end = self.span(node)
        self.add(node.lineno, start, end, "break", "loop_jump")

    def visit_AugAssign(self, node: ast.AugAssign) -> None:
        replacement = _ARITH.get(type(node.op))
        if replacement is not None:
            found = self.operator_span(node.target, node.value, _SYMBOL[type(node.op)] + "=")
            if found is not None:
                self.add(node.lineno, *found, replacement + "=", "arith")
        start, end = self.span(node)
        self.add(node.lineno, start, end, "pass", "statement_removed")
        self.generic_visit(node)

    def visit_BinOp(self, node: ast.BinOp) -> None:
        op = type(node.op)
        replacement = _ARITH.get(op)
        if replacement is not None:
            found = self.operator_span(node.left, node.right, _SYMBOL[op])
            if found is not None:
                self.add(self.line_of(found[0]), *found, replacement, "arith")
        if op in (ast.Add, ast.Sub):
            start, end = self.span(node)
            left_start, left_end = self.span(node.left)
            self.add(node.lineno, start, end, self.source[left_start:left_end], "drop_term")
        self.generic_visit(node)

    def visit_Compare(self, node: ast.Compare) -> None:
        left: ast.AST = node.left
        for op, right in zip(node.ops, node.comparators, strict=True):
            op_type = type(op)
            symbol = _SYMBOL.get(op_type) or {ast.Is: "is", ast.In: "in"}.get(op_type)
            if symbol is None:  # is not / not in: the span runs from "is"/"not" to the end
                first = "is" if op_type is ast.IsNot else "not"
                found = self.operator_span(left, right, first)
                if found is not None:
                    rest = "not" if op_type is ast.IsNot else "in"
                    tail = self.operator_span_after(found[1], right, rest)
                    found = (found[0], tail) if tail is not None else None
            else:
                found = self.operator_span(left, right, symbol)
            if found is not None:
                line = self.line_of(found[0])
                if op_type in _BOUNDARY:
                    self.add(line, *found, _BOUNDARY[op_type], "boundary")
                self.add(line, *found, _NEGATE[op_type], "negate")
            left = right
        self.generic_visit(node)

    def operator_span_after(self, offset: int, right: ast.AST, word: str) -> int | None:
        gap = self.source[offset : self.span(right)[0]]
        index = gap.find(word)
        return None if index < 0 else offset + index + len(word)

    def line_of(self, offset: int) -> int:
        return bisect.bisect_right(self.offsets, offset)

    def visit_BoolOp(self, node: ast.BoolOp) -> None:
        symbol, replacement = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
        for left, right in zip(node.values, node.values[1:], strict=False):
            found = self.operator_span(left, right, symbol)
            if found is not None:
                self.add(self.line_of(found[0]), *found, replacement, "bool_op")
        self.generic_visit(node)

    def visit_UnaryOp(self, node: ast.UnaryOp) -> None:
        operator = {ast.Not: "not_removed", ast.USub: "neg_removed"}.get(type(node.op))
        if operator is not None:  # the keyword / sign alone goes: "not (a)" -> " (a)"
            start, _ = self.span(node)
            width = 3 if isinstance(node.op, ast.Not) else 1
            self.add(node.lineno, start, start + width, "", operator)
        if not (isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant)):
            self.generic_visit(node)  # -1: the literal is mutated as a whole (below)
        else:
            self._number(node.operand, negative_of=node)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, bool):
            start, end = self.span(node)
            self.add(node.lineno, start, end, str(not node.value), "bool_const")
        elif isinstance(node.value, int | float):
            self._number(node)

    def _number(self, node: ast.Constant, negative_of: ast.UnaryOp | None = None) -> None:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            return
        whole = negative_of if negative_of is not None else node
        if negative_of is not None:
            value = -value
        if isinstance(value, int):
            mutated: int | float = 0 if value == 1 else value + 1
        else:
            mutated = 1.0 if value == 0.0 else value + 1.0
        start, end = self.span(whole)
        text = repr(mutated)
        self.add(whole.lineno, start, end, f"({text})" if mutated < 0 else text, "number")  # type: ignore[attr-defined]


def _is_exempt_condition(test: ast.expr) -> bool:
    """``if TYPE_CHECKING:`` and ``if __name__ == "__main__":`` are not mutated."""
    if isinstance(test, ast.Name) and test.id == "TYPE_CHECKING":
        return True
    return isinstance(test, ast.Compare) and ast.unparse(test).startswith("__name__ ==")


def generate_mutants(source: str) -> list[Mutant]:
    """Every mutant of ``source`` whose code differs, in source order (exhaustive).

    Raises
    ------
    MutationError
        When ``source`` is not valid Python.
    """
    try:
        tree = ast.parse(source)
    except SyntaxError as error:
        raise MutationError(f"cannot parse the source: {error}") from error
    collector = _Collector(source)
    module_statement = ast.Pass(lineno=1, col_offset=0, end_lineno=1, end_col_offset=0)
    collector._statements.append(module_statement)
    for statement in tree.body:
        collector.visit(statement)
    original = ast.dump(tree)
    unique: dict[tuple[int, int, str], Mutant] = {}
    for mutant in collector.mutants:
        unique.setdefault((mutant.start, mutant.end, mutant.replacement), mutant)
    kept = []
    for mutant in sorted(
        unique.values(), key=lambda m: (m.start, m.end, m.operator, m.replacement)
    ):
        try:
            mutated = ast.dump(ast.parse(mutant.apply(source)))
        except SyntaxError:
            continue
        if mutated != original:
            kept.append(mutant)
    return kept


def select_mutants(
    mutants: Sequence[Mutant],
    sample: int | None,
    seed: int,
    lines: Collection[int] | None = None,
) -> list[Mutant]:
    """All ``mutants``, or a seeded random ``sample`` of them kept in source order; with
    ``lines``, only those on these 1-based source lines (before sampling).
    """
    if lines is not None:
        mutants = [m for m in mutants if m.line in lines]
    if sample is None or sample >= len(mutants):
        return list(mutants)
    chosen = sorted(random.Random(seed).sample(range(len(mutants)), sample))
    return [mutants[index] for index in chosen]


# ----------------------------------------------------------------------------- running the tests
@contextlib.contextmanager
def mutated_file(path: Path, text: str) -> Iterator[None]:
    """Write ``text`` over ``path`` for the block; the original comes back afterwards.

    The original bytes are kept in a backup beside the file until they are restored (a run cut
    by SIGKILL leaves it: the next run refuses to start until it is put back). The mutant gets
    an mtime of its own and its cached bytecode is removed, so Python compiles the mutant.
    """
    backup = path.with_name(f".{path.name}.mutation-backup")
    if backup.exists():
        raise MutationError(f"{backup} exists: an earlier run was cut; restore {path} from it")
    original = path.read_bytes()
    stat = path.stat()
    backup.write_bytes(original)
    try:
        path.write_text(text, encoding="utf-8")
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 2_000_000_000))
        for cached in (path.parent / "__pycache__").glob(f"{path.stem}.*.pyc"):
            cached.unlink(missing_ok=True)
        yield
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        backup.unlink()


def _test_environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # no mutant bytecode left behind
    plugin_dir = str(Path(__file__).resolve().parent)
    env["PYTHONPATH"] = plugin_dir + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra or {})
    return env


def _pytest_arguments(tests: Sequence[str], timeout: float) -> list[str]:
    return [
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-p",
        "mutation_score",
        # pytest-timeout only as a backstop: this script's own timeout comes first
        f"--timeout={int(2 * timeout) + 10}",
        *tests,
    ]


def run_pytest(
    tests: Sequence[str],
    root: Path,
    timeout: float,
    extra_env: dict[str, str] | None = None,
    fork: bool = False,
) -> tuple[str, float, str]:
    """Run pytest on ``tests`` from ``root``: (status, wall seconds, output tail).

    status: "passed", "failed" (a test failed or collection failed), "no_tests", "timeout".
    ``fork``: pytest runs in a fork of this process (its third-party imports preloaded, see
    ``preload``) instead of a new interpreter. On timeout the run gets SIGINT (fixtures tear
    down), then its process group SIGKILL 10 s later.
    """
    env = _test_environment(extra_env)
    arguments = _pytest_arguments(tests, timeout)
    started = time.monotonic()
    with tempfile.TemporaryFile() as output:
        if fork:
            pid = _fork_pytest(arguments, root, env, output.fileno())
        else:
            command = [sys.executable, "-m", "pytest", *arguments]
            pid = subprocess.Popen(
                command,
                cwd=root,
                env=env,
                stdout=output,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            ).pid
        try:
            code = _wait(pid, timeout)
        except BaseException:  # Ctrl-C / SIGTERM of this script: the run goes too
            _stop_group(pid)
            raise
        if code is None:
            status = "timeout"
            _stop_group(pid)
        else:
            status = {0: "passed", 5: "no_tests"}.get(code, "failed")
        output.seek(0)
        text = output.read().decode("utf-8", "replace")
    seconds = time.monotonic() - started
    if status == "failed" and "+ Timeout +" in text:
        status = "timeout"  # pytest-timeout stopped a hung test first
    return status, seconds, text[-3000:]


def _fork_pytest(arguments: list[str], root: Path, env: dict[str, str], output: int) -> int:
    """Start ``pytest.main(arguments)`` in a child of this process, in a session of its own."""
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        return pid
    code = 3
    try:
        os.setsid()
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(output, 1)
        os.dup2(output, 2)
        os.chdir(root)
        os.environ.clear()
        os.environ.update(env)
        sys.dont_write_bytecode = True
        # as `python -m pytest` from root: root first; this file importable as the plugin
        sys.path[:0] = [str(root), str(Path(__file__).resolve().parent)]
        import pytest

        code = int(pytest.main(arguments))
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:  # the fork must never return into the caller
        code = 3
    finally:
        os._exit(code)


def _wait(pid: int, timeout: float) -> int | None:
    """Exit code of child ``pid`` (a signal's death -> 128 + signal), None after ``timeout`` s."""
    descriptor = os.pidfd_open(pid)
    try:
        ready, _, _ = select.select([descriptor], [], [], timeout)
    finally:
        os.close(descriptor)
    if not ready:
        return None
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status) if os.WIFEXITED(status) else 128 + os.WTERMSIG(status)


def _stop_group(pid: int) -> None:
    """SIGINT to the process group of child ``pid`` (fixtures tear down), SIGKILL 10 s later."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pid, signal.SIGINT)
    if _wait(pid, 10.0) is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def preload(module_names: Sequence[str]) -> int:
    """Import the third-party modules a baseline run imported, so that forks start warm.

    Returns how many imported. The project's own modules are never in the list (see the
    plugin's ``pytest_unconfigure``): a fork imports them afresh, mutated.
    """
    loaded = 0
    for name in module_names:
        if name in sys.modules:
            continue
        try:
            importlib.import_module(name)
        except Exception:  # a module that imports only under pytest: skipped
            continue
        loaded += 1
    return loaded


def _is_project_module(module: object, root: str) -> bool:
    """A module from ``root`` outside any site-packages: a file that a mutant may change."""
    paths = [getattr(module, "__file__", None) or "", *list(getattr(module, "__path__", []) or [])]
    for path in paths:
        if not path:
            continue
        real = os.path.realpath(path)
        if real.startswith(root + os.sep) and f"{os.sep}site-packages{os.sep}" not in real:
            return True
    return False


def tests_for(mutant: Mutant, line_tests: dict[int, set[str]]) -> set[str] | None:
    """Node ids to run on ``mutant``: None = all covering tests, empty = none runs its code."""
    first, last = mutant.statement_lines
    contexts: set[str] = set()
    for line in range(first, last + 1):
        contexts |= line_tests.get(line, set())
    if not mutant.in_function or "" in contexts:
        return None
    return contexts


def mutation_run(
    name: str,
    source_path: str,
    tests: Sequence[str],
    root: Path = REPO,
    sample: int | None = None,
    seed: int = 0,
    timeout_factor: float = 3.0,
    timeout_min: float = 20.0,
    fork: bool = True,
    progress: bool = True,
    lines: Collection[int] | None = None,
) -> ModuleResult:
    """Run every selected mutant of one module under its covering tests.

    The baseline runs in a new interpreter; with ``fork`` the mutants run in forks of this
    process after the baseline's third-party imports are preloaded here (the unmutated module
    must pass that way too), else each in a new interpreter.

    Raises
    ------
    MutationError
        When a file is missing or the covering tests fail unmutated.
    """
    path = (root / source_path).resolve()
    if not path.is_file():
        raise MutationError(f"{name}: no source file {path}")
    for test in tests:
        if not (root / test).exists():
            raise MutationError(f"{name}: no test path {root / test}")
    source = path.read_text(encoding="utf-8")
    mutants = generate_mutants(source)
    selected = select_mutants(mutants, sample, seed, lines)
    with tempfile.TemporaryDirectory(prefix="mutation_") as scratch:
        coverage_file = Path(scratch) / "coverage.json"
        env = {
            "MUTATION_COVERAGE_TARGET": str(path),
            "MUTATION_COVERAGE_OUT": str(coverage_file),
            "MUTATION_ROOT": str(root.resolve()),
        }
        status, baseline, tail = run_pytest(tests, root, 3600.0, env)
        if status != "passed" or not coverage_file.is_file():
            raise MutationError(f"{name}: the covering tests do not pass unmutated:\n{tail}")
        recorded = json.loads(coverage_file.read_text(encoding="utf-8"))
    line_tests = {int(line): set(contexts) for line, contexts in recorded["lines"].items()}
    if fork:
        preload(recorded["modules"])
        status, _, tail = run_pytest(tests, root, 3600.0, fork=True)
        if status != "passed":
            raise MutationError(f"{name}: the unmutated tests fail in a fork (--no-fork):\n{tail}")
    timeout = max(timeout_min, timeout_factor * baseline)
    result = ModuleResult(name, source_path, tuple(tests), len(mutants), baseline, timeout)
    result.source = source
    result.selected = len(selected)
    try:
        for index, mutant in enumerate(selected, start=1):
            result.outcomes.append(
                _run_mutant(mutant, path, source, tests, line_tests, root, timeout, fork)
            )
            if progress:
                last = result.outcomes[-1]
                print(
                    f"[{name} {index}/{len(selected)}] line {mutant.line} {mutant.operator}: "
                    f"{last.status} ({last.seconds:.1f} s, {last.tests_run} tests)",
                    file=sys.stderr,
                    flush=True,
                )
    except KeyboardInterrupt:
        result.interrupted = True
    return result


def _run_mutant(
    mutant: Mutant,
    path: Path,
    source: str,
    tests: Sequence[str],
    line_tests: dict[int, set[str]],
    root: Path,
    timeout: float,
    fork: bool,
) -> Outcome:
    selection = tests_for(mutant, line_tests)
    if selection is not None and not selection:
        return Outcome(mutant, "not_covered", 0.0, 0)
    node_ids = sorted(selection) if selection is not None else list(tests)
    with mutated_file(path, mutant.apply(source)):
        status, seconds, _ = run_pytest(node_ids, root, timeout, fork=fork)
        if status == "timeout":  # a hang, or a load spike on a shared machine: once more
            status, seconds, _ = run_pytest(node_ids, root, 2.0 * timeout, fork=fork)
    outcome = {"passed": "survived", "timeout": "timeout"}.get(status, "killed")
    return Outcome(mutant, outcome, seconds, len(node_ids))


# ----------------------------------------------------------------------------- report
def module_report(result: ModuleResult) -> str:
    """The markdown section of one module: counts, score, every survivor with its diff."""
    survivors = [o for o in result.outcomes if o.status in ("survived", "not_covered")]
    cut = " (INTERRUPTED)" if result.interrupted else ""
    lines = [
        f"## {result.name} ({result.source_path})",
        "",
        f"Covering tests: {', '.join(result.tests)}",
        f"Mutants: {len(result.outcomes)} run of {result.selected} selected of "
        f"{result.total_mutants} generated{cut}; baseline "
        f"{result.baseline_seconds:.1f} s, timeout {result.timeout_seconds:.0f} s per mutant; "
        f"mutant runs {sum(o.seconds for o in result.outcomes):.0f} s in total.",
        "",
        "| killed | timeout | survived | not covered | score |",
        "|---|---|---|---|---|",
        f"| {result.count('killed')} | {result.count('timeout')} | {result.count('survived')} "
        f"| {result.count('not_covered')} | {100 * result.score:.1f} % |",
        "",
    ]
    if survivors:
        lines += ["Survivors:", ""]
        for outcome in survivors:
            mutant = outcome.mutant
            note = " (not covered)" if outcome.status == "not_covered" else ""
            lines += [
                f"- `{result.source_path}:{mutant.line}` {mutant.operator}{note}",
                "",
                "  ```diff",
                *("  " + line for line in mutant.diff(result.source).splitlines()),
                "  ```",
            ]
        lines.append("")
    return "\n".join(lines)


def summary_table(results: Sequence[ModuleResult]) -> str:
    lines = [
        "| module | killed / mutants | timeout | survived | not covered | score |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        killed = r.count("killed") + r.count("timeout")
        lines.append(
            f"| {r.name} | {killed} / {len(r.outcomes)} | {r.count('timeout')} "
            f"| {r.count('survived')} | {r.count('not_covered')} | {100 * r.score:.1f} % |"
        )
    return "\n".join(lines)


def modules_table() -> str:
    """The table of modules and covering tests (markdown), for ``--list`` and the README."""
    lines = ["| module | source | covering tests |", "|---|---|---|"]
    for name, (source, tests) in MODULES.items():
        lines.append(f"| {name} | `{source}` | {', '.join(f'`{t}`' for t in tests)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("modules", nargs="*", help="names of MODULES, or 'all'")
    parser.add_argument("--list", action="store_true", help="print the module table and exit")
    parser.add_argument("--sample", type=int, help="keep a seeded random N of the mutants")
    parser.add_argument("--seed", type=int, default=0, help="seed of --sample (default 0)")
    parser.add_argument(
        "--lines",
        type=lambda text: frozenset(int(line) for line in text.split(",")),
        help="only the mutants on these source lines, e.g. 58,110 (re-check a record's "
        "survivors after new tests; one module)",
    )
    parser.add_argument("--timeout-factor", type=float, default=3.0)
    parser.add_argument("--timeout-min", type=float, default=20.0, help="seconds")
    parser.add_argument("--output", type=Path, help="also write the markdown report here")
    parser.add_argument(
        "--no-fork", action="store_true", help="each mutant run in a new interpreter (slower)"
    )
    args = parser.parse_args(argv)
    if args.list:
        print(modules_table())
        return 0
    names = list(MODULES) if args.modules == ["all"] else args.modules
    unknown = [name for name in names if name not in MODULES]
    if not names or unknown:
        parser.error(f"name modules of the table (--list), or 'all'; unknown: {unknown}")
    if args.sample is not None and args.sample < 1:
        parser.error("--sample must be at least 1")
    if args.lines is not None and len(names) != 1:
        parser.error("--lines names lines of one module")
    command = " ".join(["python", "benchmarks/mutation_score.py", *(argv or sys.argv[1:])])
    header = [
        "# Mutation scores",
        "",
        f"Command: `{command}` (niceness {os.nice(0)}), started "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, git "
        f"{_git_revision()}, 1-min load at start {os.getloadavg()[0]:.2f}.",
        "",
    ]
    results = []
    interrupted = False

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        for name in names:
            source, tests = MODULES[name]
            result = mutation_run(
                name,
                source,
                tests,
                sample=args.sample,
                seed=args.seed,
                timeout_factor=args.timeout_factor,
                timeout_min=args.timeout_min,
                fork=not args.no_fork,
                lines=args.lines,
            )
            results.append(result)
            if result.interrupted:
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    except MutationError as error:
        print(f"mutation_score.py: {error}", file=sys.stderr)
        return 2
    report = "\n".join([*header, summary_table(results), "", *(module_report(r) for r in results)])
    print(report)
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(report + "\n", encoding="utf-8")
    return 130 if interrupted else 0


def _git_revision() -> str:
    done = subprocess.run(
        ["git", "-C", str(REPO), "describe", "--always", "--dirty"],
        capture_output=True,
        text=True,
        check=False,
    )
    return done.stdout.strip() or "unknown"


# ----------------------------------------------------------------------------- pytest plugin
def pytest_configure(config: object) -> None:
    """Reproducible hypothesis runs; per-test coverage of one file in the baseline run."""
    try:
        from hypothesis import settings
    except ImportError:
        pass
    else:
        settings.register_profile("mutation", database=None, derandomize=True, deadline=None)
        settings.load_profile("mutation")
    target = os.environ.get("MUTATION_COVERAGE_TARGET")
    if target:
        import coverage

        tracer = coverage.Coverage(data_file=None, include=[target], branch=False)
        tracer.start()
        _PLUGIN_STATE["coverage"] = tracer


_PLUGIN_STATE: dict[str, object] = {}


def pytest_runtest_setup(item: object) -> None:
    tracer = _PLUGIN_STATE.get("coverage")
    if tracer is not None:
        tracer.switch_context(item.nodeid)  # type: ignore[attr-defined]


def pytest_runtest_logfinish(nodeid: str, location: object) -> None:
    tracer = _PLUGIN_STATE.get("coverage")
    if tracer is not None:
        tracer.switch_context("")  # type: ignore[attr-defined]


def pytest_unconfigure(config: object) -> None:
    tracer = _PLUGIN_STATE.pop("coverage", None)
    if tracer is None:
        return
    tracer.stop()  # type: ignore[attr-defined]
    data = tracer.get_data()  # type: ignore[attr-defined]
    target = os.path.realpath(os.environ["MUTATION_COVERAGE_TARGET"])
    lines: dict[int, list[str]] = {}
    for measured in data.measured_files():
        if os.path.realpath(measured) == target:
            for line, contexts in data.contexts_by_lineno(measured).items():
                lines.setdefault(line, []).extend(contexts)
    root = os.path.realpath(os.environ["MUTATION_ROOT"])
    modules = [
        name
        for name, module in list(sys.modules.items())
        if name != "__main__" and not _is_project_module(module, root)
    ]
    record = {"lines": lines, "modules": modules}  # line -> node ids ("" = outside a test)
    Path(os.environ["MUTATION_COVERAGE_OUT"]).write_text(json.dumps(record), encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
