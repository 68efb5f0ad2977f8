"""Fuzz of ``modquad-plan`` (issue 7 item 6): generated inventory files and arguments.

Every run must end with exit status 0 (a plan), 1 (a one-line ``modquad-plan: error: ...``) or 2
(an argparse usage error), never with a traceback, within its bounds. The generated cases run
``cli.main`` in-process (the console script's own entry point) so a hundred of them take seconds;
a few of the cases issue 7 reported as tracebacks or kills also run through the installed
executable, checked at the process level.
"""

from __future__ import annotations

from contextlib import redirect_stderr, redirect_stdout
import io
import os
from pathlib import Path
import shutil
import subprocess
import tempfile

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import pytest
import yaml

from modquad_common import limits
from modquad_common.bounded_reader import MAX_INVENTORY_FILE_BYTES, MAX_NESTING_DEPTH
from modquad_common.inventory import MAX_MODULES
from modquad_opt.cli import main

#: Generated CLI runs per test run (the service fuzz in tests/ adds its own).
FUZZ_RUNS = 100

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 5e-324, 1e-200, 1e200, 1e308, 10**30, limits.MAX_MODULE_MASS * 2]),
    st.floats(min_value=0.5, max_value=6.0),
)
SCALARS = st.one_of(NUMBERS, st.text(max_size=12), st.none(), st.booleans(), st.integers())
MODULE = st.fixed_dictionaries(
    {},
    optional={
        "id": st.one_of(st.text(max_size=10), st.integers(), st.just("x" * 200)),
        "mass": st.one_of(SCALARS, st.floats(0.5, 5.5)),
        "inertia": st.one_of(st.lists(NUMBERS, max_size=4), SCALARS, st.just([0.05, 0.05, 0.03])),
        "max_thrust": st.one_of(SCALARS, st.floats(20.0, 200.0)),
    },
)
GOOD_MODULE = st.builds(
    lambda k, m, j, t: {"id": f"m{k}", "mass": m, "inertia": [j, j, 0.7 * j], "max_thrust": t},
    st.integers(0, 10**6),
    st.floats(0.5, 5.5),
    st.floats(0.01, 0.2),
    st.floats(20.0, 200.0),
)


@st.composite
def inventory_texts(draw) -> str:
    kind = draw(st.sampled_from(["good", "mixed", "garbage", "yaml-tricks", "count"]))
    if kind == "good":
        modules = draw(st.lists(GOOD_MODULE, min_size=0, max_size=6))
        return yaml.safe_dump({"modules": [dict(m, id=f"m{k}") for k, m in enumerate(modules)]})
    if kind == "mixed":
        modules = draw(st.lists(st.one_of(MODULE, GOOD_MODULE, SCALARS), max_size=6))
        document = draw(st.sampled_from([{"modules": modules}, modules, {"name": "x"}, None]))
        return yaml.safe_dump(document)
    if kind == "garbage":
        return draw(st.text(max_size=200))
    if kind == "count":
        row = "  - {id: m%d, mass: 2, inertia: [0.05, 0.05, 0.03], max_thrust: 60}\n"
        count = draw(st.sampled_from([MAX_MODULES + 1, 3 * MAX_MODULES]))
        return "modules:\n" + "".join(row % k for k in range(count))
    depth = draw(st.integers(1, 3 * MAX_NESTING_DEPTH))
    return draw(
        st.sampled_from(
            [
                "modules: " + "[" * depth + "]" * depth + "\n",
                "a: &a [x, x, x]\nb: &b [*a, *a, *a]\nc: &c [*b, *b, *b]\n"
                "modules: [{id: *c, mass: 1}]\n",
                "modules: &m [*m]\n",
                "modules: !!python/object:os.system [ls]\n",
                "modules: [{id: a, mass: " + "9" * 5000 + "}]\n",
                "\t\x00 modules: [\n",
            ]
        )
    )


FLOAT_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8),
    st.sampled_from(["1e200", "1e-200", "0", "-1", "nan", "0.4", "1e400"]),
)


@st.composite
def argument_lists(draw, inventory: str, scratch: Path) -> list[str]:
    method = draw(st.sampled_from(["default", "default", "exhaustive", "ga1", "ga2", "annealing"]))
    argv = [inventory, "--quiet", "--method", method]
    if method.startswith("ga"):  # a full GA run takes seconds: fuzz its budget near one generation
        argv += ["--time-limit", draw(st.sampled_from(["1e-9", "0.02", "nan", "-1", "1e300"]))]
    elif method == "exhaustive":
        argv += ["--time-limit", draw(st.sampled_from(["0.2", "0.05", "inf", "-3"]))]
    elif draw(st.booleans()):
        argv += ["--time-limit", draw(FLOAT_TEXT)]
    for option in ("--module-size", "--lambda1", "--lambda2"):
        if draw(st.integers(0, 3)) == 0:
            argv += [option, draw(FLOAT_TEXT)]
    if draw(st.booleans()):
        argv += ["--seed", draw(st.one_of(st.integers(-5, 2**64).map(str), st.text(max_size=6)))]
    if draw(st.integers(0, 3)) == 0:
        name = draw(st.sampled_from(["out.json", "out.yaml", "out.txt", "no/dir/out.json", ""]))
        argv += ["--output", str(scratch / name) if name else ""]
    if draw(st.integers(0, 9)) == 0:
        argv += ["--plot", str(scratch / "no" / "dir" / "x.png")]
    if draw(st.integers(0, 9)) == 0:
        argv.append(draw(st.sampled_from(["--no-hover-constraint", "--bogus", "extra"])))
    return argv


def run_main(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit_:  # argparse: usage errors exit 2
            code = exit_.code
    return code, out.getvalue(), err.getvalue()


def test_fuzzed_cli_runs_end_with_a_plan_or_a_one_line_reason(tmp_path):
    runs = []

    @settings(
        max_examples=FUZZ_RUNS,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
    @given(st.data())
    def one_run(data):
        scratch = Path(tempfile.mkdtemp(dir=tmp_path))
        inventory = scratch / "inventory.yaml"
        inventory.write_text(data.draw(inventory_texts()), encoding="utf-8")
        argv = data.draw(argument_lists(str(inventory), scratch))
        try:
            code, out, err = run_main(argv)
        finally:
            shutil.rmtree(scratch)
        runs.append(code)
        assert "Traceback" not in out + err
        assert code in (0, 1, 2), (argv, code, err)
        if code == 0:
            assert "fitness" in out and "layout" in out
        elif code == 1:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("modquad-plan: error: "), err
            assert len(err) < 1000
        else:
            assert "error:" in err and len(err) < 2000

    one_run()
    assert len(runs) >= FUZZ_RUNS


# ---------------------------------------------------------------- the installed executable


def installed_cli() -> Path:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / "modquad_opt" / "modquad-plan"
        if prefix and candidate.is_file():
            return candidate
    found = shutil.which("modquad-plan")
    if found is None:
        pytest.skip(
            "modquad-plan is not installed (run ros2_ws/bootstrap.sh and source ros2_ws/env.sh)"
        )
    return Path(found)


def issue_cases(tmp_path: Path) -> list[list[str]]:
    comments = tmp_path / "comments.yaml"
    with open(comments, "wb") as stream:
        stream.truncate(6 * MAX_INVENTORY_FILE_BYTES)
    bomb = tmp_path / "bomb.yaml"
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 10)]
    bomb.write_text(
        "\n".join(lines)
        + "\nmodules:\n  - {id: *a9, mass: 1, inertia: [1, 1, 1], max_thrust: 9}\n"
    )
    deep = tmp_path / "deep.yaml"
    deep.write_text("modules: " + "[" * 100_000 + "]" * 100_000 + "\n")
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(
        yaml.safe_dump(
            {
                "modules": [
                    {"id": f"m{k}", "mass": 1e308, "inertia": [0.1, 0.1, 0.1], "max_thrust": 60.0}
                    for k in range(5)
                ]
            }
        )
    )
    return [
        [str(comments)],
        [str(bomb)],
        [str(deep)],
        [str(heavy)],
        ["five_equal", "--module-size", "1e200"],
        ["five_equal", "--module-size", "1e-200"],
        ["five_equal", "--seed", "1", "--plot", str(tmp_path / "no" / "dir" / "x.png")],
    ]


def test_issue_cases_through_the_installed_executable(tmp_path):
    executable = installed_cli()
    for argv in issue_cases(tmp_path):
        done = subprocess.run(
            [str(executable), *argv, "--quiet"], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 1, (argv, done.returncode, done.stderr[-500:])
        assert "Traceback" not in done.stderr and done.stderr.startswith(
            "modquad-plan: error: "
        ), done.stderr
        assert len(done.stderr) < 1000
