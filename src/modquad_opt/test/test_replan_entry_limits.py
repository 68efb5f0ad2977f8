"""The re-planning entry points against careless and hostile input (issue 16 items 2, 3, 11):
``modquad-plan --from`` honours or refuses ``--lambda3`` and ``--method`` by name,
``modquad-replan-fault`` refuses NaN/inf timeouts, out-of-range seeds and bad topic names in one
``error:`` line, and ``--from`` structure files with out-of-range AIM entries, integer ids or
numbers of thousands of digits are refused with the reason (no traceback, nothing leaked).

Everything runs in-process (the console scripts' own ``main``); one case runs the installed
``modquad-replan-fault`` for its timeout message (no ROS node needed: it waits and gives up).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess

import numpy as np
import pytest
import yaml

from modquad_common.bounded_reader import MAX_INTEGER_DIGITS
from modquad_common.cli_types import QUOTED_ARGUMENT_CHARS, SEED_LIMIT
from modquad_common.inventory import module_to_dict
from modquad_common.limits import MAX_LAMBDA, MAX_TIME_LIMIT
from modquad_common.module_model import random_inventory
from modquad_opt.cli import main as plan_main
from modquad_opt.fault_replan_cli import build_parser, MAX_TOPIC_CHARS
from modquad_opt.fault_replan_cli import main as replan_fault_main
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.replan_settings import REPLAN_METHOD
from modquad_opt.structure_file import load_structure_file, save_result, StructureFileError

MODULES = random_inventory(6, np.random.default_rng(3), 0.4)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(inventory YAML, structure file JSON) of a six-module plan."""
    folder = tmp_path_factory.mktemp("replan")
    inventory = folder / "inventory.yaml"
    inventory.write_text(yaml.safe_dump({"modules": [module_to_dict(m) for m in MODULES]}))
    current = save_result(plan(MODULES, PlannerSettings(seed=3)), folder / "current.json")
    return inventory, current


def one_error_line(text: str, prog: str) -> str:
    lines = [line for line in text.strip().splitlines() if "error:" in line]
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error:"), text
    assert "Traceback" not in text
    return lines[0]


# ------------------------------------------------------------------ item 2: --from options


@pytest.mark.parametrize(
    "option, value, named",
    [
        ("--lambda3", "5", "--lambda3"),
        ("--lambda3", "1e-3", "--lambda3"),
        ("--method", "ga1", "--method"),
        ("--method", "default", "--method"),
        ("--method", "exhaustive", "--method"),
    ],
)
def test_item2_from_refuses_what_the_replanner_cannot_honour(
    files, tmp_path, capsys, option, value, named
):
    inventory, current = files
    output = tmp_path / "out.json"
    argv = [str(inventory), "--from", str(current), "--quiet", option, value]
    assert plan_main(argv + ["--output", str(output)]) == 1
    line = one_error_line(capsys.readouterr().err, "modquad-plan")
    assert named in line and not output.exists()


def test_item2_from_says_what_it_used_and_writes_it(files, tmp_path, capsys):
    inventory, current = files
    output = tmp_path / "out.json"
    argv = [str(inventory), "--from", str(current), "--quiet", "--seed", "1"]
    assert (
        plan_main(argv + ["--method", REPLAN_METHOD, "--lambda3", "0", "--output", str(output)])
        == 0
    )
    out = capsys.readouterr().out
    assert f"re-planned with method {REPLAN_METHOD}" in out and "lambda3 0" in out
    written = json.loads(output.read_text())
    assert written["method"] == REPLAN_METHOD and written["lambda3"] == 0.0


def test_item2_the_replan_method_needs_from(files, capsys):
    inventory, _ = files
    assert plan_main([str(inventory), "--method", REPLAN_METHOD, "--quiet"]) == 1
    assert "--from" in one_error_line(capsys.readouterr().err, "modquad-plan")


def test_item2_lambda3_out_of_range_is_refused_before_anything(files, capsys):
    inventory, current = files
    too_big = repr(MAX_LAMBDA * 10)
    assert plan_main([str(inventory), "--from", str(current), "--lambda3", too_big]) == 1
    assert "--lambda3" in one_error_line(capsys.readouterr().err, "modquad-plan")


# ------------------------------------------------------------------ item 3: modquad-replan-fault


@pytest.mark.parametrize(
    "argv",
    [
        ["--timeout", "nan"],
        ["--timeout", "inf"],
        ["--timeout", "-1"],
        ["--timeout", "0"],
        ["--timeout", "1e400"],
        ["--timeout", repr(MAX_TIME_LIMIT * 2)],
        ["--seed", "-1"],
        ["--seed", str(SEED_LIMIT)],
        ["--seed", "1" * 5000],
        ["--max-moves", "1" * 5000],
        ["--structure-topic", "bad topic"],
        ["--structure-topic", ""],
        ["--structure-topic", "/" + "x" * MAX_TOPIC_CHARS],
        ["--states-topic", "9lives"],
    ],
)
def test_item3_replan_fault_refuses_bad_options_in_one_line(capsys, argv):
    with pytest.raises(SystemExit) as exited:
        build_parser().parse_args(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    line = one_error_line(err, "modquad-replan-fault")
    assert len(line) < 200 + 2 * QUOTED_ARGUMENT_CHARS and len(err) < 2000


def test_item3_replan_fault_accepts_the_documented_ranges():
    args = build_parser().parse_args(
        [
            "--timeout",
            repr(MAX_TIME_LIMIT),
            "--seed",
            str(SEED_LIMIT - 1),
            "--max-moves",
            "-1",
            "--structure-topic",
            "relative/name",
            "--states-topic",
            "/abs/states",
        ]
    )
    assert args.timeout == MAX_TIME_LIMIT and args.seed == SEED_LIMIT - 1


def test_item3_replan_fault_gives_up_in_plain_english(ros_env_for_process):
    result = subprocess.run(
        ["modquad-replan-fault", "--timeout", "0.3", "--structure-topic", "/nobody_publishes"],
        env=ros_env_for_process,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 1
    line = one_error_line(result.stderr, "modquad-replan-fault")
    assert "no flight structure on /nobody_publishes within 0.3 s" in line
    assert "no a " not in line


@pytest.fixture
def ros_env_for_process():
    pytest.importorskip("rclpy")
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    return env


def test_item3_main_reports_its_timeout_in_one_line(capsys):
    """The same through ``main`` in-process (no traceback whatever the argument)."""
    with pytest.raises(SystemExit):
        replan_fault_main(["--timeout", "nan"])
    one_error_line(capsys.readouterr().err, "modquad-replan-fault")


# ------------------------------------------------------------------ item 11: --from files


def edited(current: Path, tmp_path: Path, change, name: str, raw: str | None = None) -> Path:
    document = json.loads(current.read_text())
    change(document)
    text = json.dumps(document)
    if raw is not None:  # a number written as literal digits (no int of 5000 digits here)
        text = text.replace('"@raw@"', raw)
    path = tmp_path / name
    path.write_text(text)
    return path


def set_first_aim(value):
    def change(document):
        document["aim"][0][0] = value

    return change


def set_module(key, value):
    def change(document):
        document["modules"][0][key] = value

    return change


@pytest.mark.parametrize(
    "name, change, raw, reason",
    [
        ("aim-int-1e30", set_first_aim("@raw@"), str(10**30), "aim entries must be integers"),
        ("aim-float-1e30", set_first_aim(1e30), None, "aim entries must be integers"),
        ("aim-past-n", set_first_aim(7), None, "aim entries must be integers 0"),
        ("id-integer", set_module("id", 7), None, "module id must be a string"),
        ("mass-digits", set_module("mass", "@raw@"), "9" * 5000, f"at most {MAX_INTEGER_DIGITS}"),
        ("thrust-digits", set_module("max_thrust", "@raw@"), "1" * 5000, "digits"),
    ],
)
def test_item11_from_files_are_refused_with_the_reason(
    files, tmp_path, capsys, name, change, raw, reason
):
    inventory, current = files
    bad = edited(current, tmp_path, change, f"{name}.json", raw)
    with pytest.raises(StructureFileError, match=reason) as refused:
        load_structure_file(bad)
    assert "set_int_max_str_digits" not in str(refused.value) and len(str(refused.value)) < 600
    assert plan_main([str(inventory), "--from", str(bad), "--quiet"]) == 1
    line = one_error_line(capsys.readouterr().err, "modquad-plan")
    assert "set_int_max_str_digits" not in line


def test_item11_yaml_numbers_of_thousands_of_digits_are_refused(files, tmp_path):
    _, current = files
    document = json.loads(current.read_text())
    document["modules"][0]["mass"] = 0.0  # replaced by the literal digits below
    text = yaml.safe_dump(document).replace("mass: 0.0", "mass: " + "7" * 5000, 1)
    path = tmp_path / "digits.yaml"
    path.write_text(text)
    with pytest.raises(
        StructureFileError, match=f"5000 digits \\(at most {MAX_INTEGER_DIGITS}\\)"
    ):
        load_structure_file(path)


def test_item11_integer_ids_in_an_inventory_are_refused_too(tmp_path):
    from modquad_common.errors import InvalidModuleError
    from modquad_common.inventory import load_inventory

    path = tmp_path / "inventory.yaml"
    entries = [module_to_dict(m) for m in MODULES]
    entries[0]["id"] = 7
    path.write_text(yaml.safe_dump({"modules": entries}))
    with pytest.raises(InvalidModuleError, match="must be a string"):
        load_inventory(path)
