"""Tests of the mutation-testing tool benchmarks/mutation_score.py (its mutants and its score).

The known answers are worked out by hand in each test: which mutants a small source has, and
which of them a small test kills, times out on, lets survive or never runs.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
import sys
import textwrap

import pytest

REPO = Path(__file__).resolve().parent.parent
_SPEC = importlib.util.spec_from_file_location(
    "mutation_score_under_test", REPO / "benchmarks" / "mutation_score.py"
)
assert _SPEC is not None and _SPEC.loader is not None
mutation_score = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = mutation_score  # dataclasses resolve their module
_SPEC.loader.exec_module(mutation_score)


def _listing(source: str) -> list[tuple[int, str, str]]:
    """(line, operator, changed line) of every mutant of ``source``, in the tool's order."""
    out = []
    for mutant in mutation_score.generate_mutants(source):
        changed = mutant.apply(source).splitlines()[mutant.line - 1].strip()
        out.append((mutant.line, mutant.operator, changed))
    return out


def test_every_operator_site_gives_its_mutants_in_source_order():
    source = textwrap.dedent(
        """\
        def f(a, b):
            if a < b and not a:
                return a + b * 2
            return -a
        """
    )
    assert _listing(source) == [
        (2, "skip_if", "if False:"),
        (2, "boundary", "if a <= b and not a:"),
        (2, "negate", "if a >= b and not a:"),
        (2, "bool_op", "if a < b or not a:"),
        (2, "not_removed", "if a < b and  a:"),
        (3, "drop_term", "return a"),
        (3, "arith", "return a - b * 2"),
        (3, "arith", "return a + b / 2"),
        (3, "number", "return a + b * 3"),
        (4, "neg_removed", "return a"),
    ]


def test_docstrings_messages_annotations_and_pragma_lines_are_not_mutated():
    source = textwrap.dedent(
        """\
        LIMIT: int = 3


        def g(x: int = 1) -> int:
            \"\"\"Doc 2.\"\"\"
            y = x + 4  # pragma: no mutate
            raise ValueError(f"bad {x + 1} {y}")
        """
    )
    assert _listing(source) == [
        (1, "number", "LIMIT: int = 4"),
        (4, "number", "def g(x: int = 0) -> int:"),
        (7, "statement_removed", "pass"),
    ]
    module_level, default, raise_statement = mutation_score.generate_mutants(source)
    assert not module_level.in_function and not default.in_function  # run at import
    assert raise_statement.in_function and raise_statement.statement_lines == (7, 7)


def test_a_sample_is_seeded_and_keeps_source_order():
    source = "\n".join(f"x{i} = {i} + {i + 1} < {i + 2}" for i in range(20)) + "\n"
    mutants = mutation_score.generate_mutants(source)
    first = mutation_score.select_mutants(mutants, 10, seed=3)
    assert first == mutation_score.select_mutants(mutants, 10, seed=3)
    assert first != mutation_score.select_mutants(mutants, 10, seed=4)
    assert len(first) == 10
    assert [m.start for m in first] == sorted(m.start for m in first)
    assert mutation_score.select_mutants(mutants, len(mutants) + 5, seed=3) == mutants


def test_lines_keep_only_the_mutants_of_those_lines():
    """Catches ``--lines`` ignored or applied after the sample (a re-check of a record's
    survivors must run every mutant of their lines).
    """
    source = "\n".join(f"x{i} = {i} + {i + 1} < {i + 2}" for i in range(20)) + "\n"
    mutants = mutation_score.generate_mutants(source)
    kept = mutation_score.select_mutants(mutants, None, 0, lines={3, 7})
    assert kept == [m for m in mutants if m.line in (3, 7)] and {m.line for m in kept} == {3, 7}
    assert mutation_score.select_mutants(mutants, len(kept), 5, lines={3, 7}) == kept


def test_tests_for_selects_by_the_coverage_of_the_changed_statement():
    covered = mutation_score.Mutant(5, 0, 1, "x", "number", (5, 6), True)
    uncovered = mutation_score.Mutant(9, 0, 1, "x", "number", (9, 9), True)
    at_import = mutation_score.Mutant(1, 0, 1, "x", "number", (1, 1), False)
    line_tests = {5: {"t.py::a"}, 6: {"t.py::b"}, 7: {""}}
    assert mutation_score.tests_for(covered, line_tests) == {"t.py::a", "t.py::b"}
    assert mutation_score.tests_for(uncovered, line_tests) == set()
    assert mutation_score.tests_for(at_import, line_tests) is None
    outside_a_test = mutation_score.Mutant(7, 0, 1, "x", "number", (7, 7), True)
    assert mutation_score.tests_for(outside_a_test, line_tests) is None


def test_a_mutated_file_comes_back_byte_for_byte_with_its_mtime(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("A = 1\n", encoding="utf-8")
    os.utime(path, ns=(1_000_000_000, 2_000_000_000))
    backup = tmp_path / ".m.py.mutation-backup"
    with pytest.raises(RuntimeError, match="inside"):
        with mutation_score.mutated_file(path, "A = 2\n"):
            assert path.read_text(encoding="utf-8") == "A = 2\n"
            assert backup.read_text(encoding="utf-8") == "A = 1\n"
            assert path.stat().st_mtime_ns != 2_000_000_000  # its bytecode is not reused
            raise RuntimeError("inside")
    assert path.read_text(encoding="utf-8") == "A = 1\n"
    assert path.stat().st_mtime_ns == 2_000_000_000
    assert not backup.exists()
    backup.write_text("A = 1\n", encoding="utf-8")  # as left by a killed run
    with pytest.raises(mutation_score.MutationError, match="earlier run was cut"):
        with mutation_score.mutated_file(path, "A = 3\n"):
            pass
    assert path.read_text(encoding="utf-8") == "A = 1\n"


TINY_MODULE = """\
def clamp(x, low, high):
    if x < low:
        return low
    if x > high:
        return high
    return x


def spin(limit):
    count = 0  # pragma: no mutate
    while True:  # pragma: no mutate
        count += 1  # pragma: no mutate
        if count >= limit:
            return count


def unused(x):
    return x + 1
"""

TINY_TEST = """\
from tiny import clamp, spin


def test_clamp():
    assert clamp(-5, 0, 10) == 0
    assert clamp(15, 0, 10) == 10
    assert clamp(5, 0, 10) == 5


def test_spin():
    assert spin(3) == 3
"""


@pytest.mark.slow
@pytest.mark.parametrize("fork", [True, False], ids=["fork", "new_interpreter"])
def test_score_of_a_tiny_module_is_the_one_worked_out_by_hand(tmp_path, fork):
    """12 mutants, their outcomes worked out by hand.

    clamp 6 (4 killed; `x <= low` and `x >= high` are equivalent: survive), spin 3 (`if False:`
    never returns: timeout; `>` and `<` killed), unused 3 (no test runs it: not covered).
    Score (4 + 2 + 1) / 12.
    """
    (tmp_path / "tiny.py").write_text(TINY_MODULE, encoding="utf-8")
    (tmp_path / "test_tiny.py").write_text(TINY_TEST, encoding="utf-8")
    result = mutation_score.mutation_run(
        "tiny",
        "tiny.py",
        ["test_tiny.py"],
        root=tmp_path,
        timeout_factor=1.0,
        timeout_min=5.0,
        fork=fork,
        progress=False,
    )
    assert result.total_mutants == len(result.outcomes) == 12
    by_status: dict[str, list[tuple[int, str]]] = {}
    for outcome in result.outcomes:
        by_status.setdefault(outcome.status, []).append(
            (outcome.mutant.line, outcome.mutant.operator)
        )
    by_status = {status: sorted(sites) for status, sites in by_status.items()}
    assert by_status == {
        "killed": [
            (2, "negate"),
            (2, "skip_if"),
            (4, "negate"),
            (4, "skip_if"),
            (13, "boundary"),
            (13, "negate"),
        ],
        "timeout": [(13, "skip_if")],
        "survived": [(2, "boundary"), (4, "boundary")],
        "not_covered": [(18, "arith"), (18, "drop_term"), (18, "number")],
    }
    assert result.score == pytest.approx(7 / 12)
    assert (tmp_path / "tiny.py").read_text(encoding="utf-8") == TINY_MODULE
    report = mutation_score.module_report(result)
    assert "`tiny.py:2` boundary" in report and "+    if x <= low:" in report
    assert "| 6 | 1 | 2 | 3 | 58.3 % |" in report


def test_a_failing_baseline_is_refused(tmp_path):
    (tmp_path / "tiny.py").write_text(TINY_MODULE, encoding="utf-8")
    (tmp_path / "test_tiny.py").write_text(TINY_TEST.replace("== 3", "== 4"), encoding="utf-8")
    with pytest.raises(mutation_score.MutationError, match="do not pass unmutated"):
        mutation_score.mutation_run(
            "tiny", "tiny.py", ["test_tiny.py"], root=tmp_path, progress=False
        )
