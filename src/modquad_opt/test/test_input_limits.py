"""Regression tests of issue 7 (planner side, no ROS): plausible ranges at every entry, bounded
file parsing, bounded messages, structure_file confinement, and no -inf layout returned as a
plan. Limits are referenced by their named constants.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import re

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import yaml

from modquad_common import bounded_reader as files
from modquad_common import limits
from modquad_common.bounded_reader import (
    allowed_directories,
    confine_path,
    json_nesting_depth,
    MAX_DOCUMENT_NODES,
    MAX_INVENTORY_FILE_BYTES,
    MAX_NESTING_DEPTH,
    MAX_STRUCTURE_FILE_BYTES,
    MAX_YAML_ALIASES,
)
from modquad_common.errors import (
    InvalidModuleError,
    InventoryFileError,
    StructureError,
    TooManyModulesError,
)
from modquad_common.inventory import (
    load_inventory,
    make_module,
    MAX_MODULES,
    Module,
    modules_from_dicts,
)
from modquad_common.limits import quote
from modquad_opt.cli import main
from modquad_opt.errors import NoOverActuatedLayoutError, SettingsError
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.structure_file import load_structure_file, save_result, StructureFileError

GOOD = {"mass": 2.0, "inertia": [0.05, 0.05, 0.03], "max_thrust": 60.0}


def entry(k: int, **overrides) -> dict:
    return {"id": f"m{k}", **GOOD, **overrides}


def write_inventory(path: Path, entries: list[dict]) -> Path:
    path.write_text(yaml.safe_dump({"modules": entries}))
    return path


def run_cli(argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- ranges (named constants)

RANGES = [
    ("mass", limits.MIN_MODULE_MASS, limits.MAX_MODULE_MASS),
    ("max_thrust", limits.MIN_MAX_THRUST, limits.MAX_MAX_THRUST),
]


@pytest.mark.parametrize("field, low, high", RANGES)
def test_module_quantities_inside_their_range_pass_and_outside_are_refused(field, low, high):
    for value in (low, high):
        make_module("a", **{**GOOD, field: value})
    refused_zero = (0.0,) if field == "mass" else ()  # max_thrust 0 = a passive module
    for value in (
        low / 2,
        high * 2,
        *refused_zero,
        -low,
        5e-324,
        1e308,
        math.nan,
        math.inf,
        10**400,
        True,
        "2",
    ):
        with pytest.raises(InvalidModuleError, match=f"'a': {field} must be"):
            make_module("a", **{**GOOD, field: value})


def test_inertia_range_and_every_moment_checked():
    low, high = limits.MIN_MODULE_INERTIA, limits.MAX_MODULE_INERTIA
    make_module("a", 2.0, [low, high, low], 60.0)
    for k in range(3):
        for value in (low / 2, high * 2, 1e200, 1e308, 5e-324):
            moments = [0.05, 0.05, 0.03]
            moments[k] = value
            with pytest.raises(
                InvalidModuleError, match=rf"inertia\[{k}\] must be in \[{low:g}, {high:g}\]"
            ):
                make_module("a", 2.0, moments, 60.0)


def test_zero_max_thrust_is_a_passive_module_and_the_range_holds_above_it():
    # issue 11: the one named function accepts exactly 0 (a passive module) and nothing else
    # below MIN_MAX_THRUST.
    assert limits.check_max_thrust(0.0, "max_thrust", InvalidModuleError) == 0.0
    with pytest.raises(InvalidModuleError, match="max_thrust must be in"):
        limits.check_max_thrust(limits.MIN_MAX_THRUST / 2, "max_thrust", InvalidModuleError)


def test_module_id_length_is_bounded_and_the_message_is_short():
    make_module("x" * limits.MAX_MODULE_ID_LENGTH, **GOOD)
    with pytest.raises(
        InvalidModuleError, match=f"longer than {limits.MAX_MODULE_ID_LENGTH}"
    ) as caught:
        make_module("x" * 1_000_000, **GOOD)
    assert len(str(caught.value)) < 8 * limits.MAX_QUOTED_CHARS


@pytest.mark.parametrize(
    "field, low, high",
    [
        ("module_size", limits.MIN_MODULE_SIZE, limits.MAX_MODULE_SIZE),
        ("lambda1", 0.0, limits.MAX_LAMBDA),
        ("lambda2", 0.0, limits.MAX_LAMBDA),
        ("time_limit", 0.0, limits.MAX_TIME_LIMIT),
    ],
)
def test_planner_settings_ranges(field, low, high):
    PlannerSettings(**{field: high}).validated()
    if low > 0:
        PlannerSettings(**{field: low}).validated()
    for value in (high * 2, -1.0, 1e200, math.nan, math.inf) + (
        (low / 2, 1e-200) if low > 0 else ()
    ):
        with pytest.raises(SettingsError, match=f"{field} must be"):
            PlannerSettings(**{field: value}).validated()


def test_module_count_is_checked_before_the_modules():
    # More than MAX_MODULES entries of garbage: refused by count, not by the first bad entry.
    with pytest.raises(TooManyModulesError, match=f"at most {MAX_MODULES}"):
        modules_from_dicts([None] * (MAX_MODULES + 1))


def test_extremes_of_every_range_plan_without_overflow():
    """Every combination of range ends the maths must survive (item 7: no 'internal error')."""
    for mass, spread in ((limits.MIN_MODULE_MASS, 0.1), (limits.MAX_MODULE_MASS, -0.1)):
        for inertia in (limits.MIN_MODULE_INERTIA, limits.MAX_MODULE_INERTIA):
            for size in (limits.MIN_MODULE_SIZE, limits.MAX_MODULE_SIZE):
                modules = [
                    Module(f"m{k}", mass * (1 + spread * k), (inertia,) * 3, limits.MAX_MAX_THRUST)
                    for k in range(5)
                ]
                result = plan(
                    modules,
                    PlannerSettings(
                        seed=0,
                        module_size=size,
                        lambda1=limits.MAX_LAMBDA,
                        lambda2=limits.MAX_LAMBDA,
                    ),
                )
                assert result.structure.over_actuated and math.isfinite(result.fitness)
                assert math.isfinite(result.condition) and result.sigma_min > 0


# ---------------------------------------------------------------- bounded messages


def test_quote_is_bounded_for_huge_and_shared_values():
    assert len(quote("x" * 10**6)) < 5 * limits.MAX_QUOTED_CHARS
    assert "bits" in quote(10**5000)
    shared = ["x"] * 9
    for _ in range(10):  # 9^10 strings if expanded: the alias bomb of item 5
        shared = [shared] * 9
    assert len(quote(shared)) < 5 * limits.MAX_QUOTED_CHARS
    assert len(quote(b"\0" * 10**6)) < 40


# ---------------------------------------------------------------- bounded files


def alias_bomb(levels: int = 10, width: int = 9) -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * width)}]" for k in range(1, levels)]
    return (
        "\n".join(lines)
        + f"\nmodules:\n  - {{id: *a{levels - 1}, mass: 1, inertia: [1, 1, 1], max_thrust: 9}}\n"
    )


def test_alias_bomb_inventory_is_refused_without_expanding(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb())
    assert path.stat().st_size < 1024
    with pytest.raises(
        InventoryFileError, match=f"more than {MAX_DOCUMENT_NODES} nodes"
    ) as caught:
        load_inventory(path)
    assert len(str(caught.value)) < 400


def test_alias_bomb_structure_file_is_refused(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb() + "aim: []\nmodule_size: 0.4\n")
    with pytest.raises(StructureFileError, match=f"more than {MAX_DOCUMENT_NODES} nodes"):
        load_structure_file(path)


def test_too_many_aliases_and_recursive_aliases_are_refused(tmp_path):
    path = tmp_path / "aliases.yaml"
    path.write_text(
        "m: &m {id: a, mass: 1, inertia: [1, 1, 1], max_thrust: 9}\nmodules: ["
        + ", ".join(["*m"] * (MAX_YAML_ALIASES + 1))
        + "]\n"
    )
    with pytest.raises(InventoryFileError, match=f"more than {MAX_YAML_ALIASES} YAML aliases"):
        load_inventory(path)
    path.write_text("modules: &a [*a]\n")
    with pytest.raises(InventoryFileError, match="recursive"):
        load_inventory(path)


def test_deep_yaml_and_json_are_refused(tmp_path):
    deep_map = "modules:\n" + "".join(
        " " * k + f"k{k}:\n" for k in range(1, 2 * MAX_NESTING_DEPTH)
    )
    (tmp_path / "map.yaml").write_text(deep_map)
    with pytest.raises(InventoryFileError, match=f"nested deeper than {MAX_NESTING_DEPTH}"):
        load_inventory(tmp_path / "map.yaml")
    (tmp_path / "list.yaml").write_text("modules: " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(InventoryFileError):
        load_inventory(tmp_path / "list.yaml")
    (tmp_path / "deep.json").write_text('{"modules": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(StructureFileError, match=f"nested deeper than {MAX_NESTING_DEPTH}"):
        load_structure_file(tmp_path / "deep.json")


def test_files_over_the_byte_limit_are_refused_unread(tmp_path):
    big = tmp_path / "comments.yaml"
    with open(big, "wb") as stream:  # sparse: 60 MB of zeros would be the same refusal
        stream.truncate(60 * 1024 * 1024)
    with pytest.raises(
        InventoryFileError, match=f"larger than the limit of {MAX_INVENTORY_FILE_BYTES} bytes"
    ):
        load_inventory(big)
    big_json = tmp_path / "big.json"
    with open(big_json, "wb") as stream:
        stream.truncate(MAX_STRUCTURE_FILE_BYTES + 1)
    with pytest.raises(
        StructureFileError, match=f"larger than the limit of {MAX_STRUCTURE_FILE_BYTES} bytes"
    ):
        load_structure_file(big_json)


def test_non_regular_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(InventoryFileError, match="not a regular file"):
        files.read_text(fifo, InventoryFileError, MAX_INVENTORY_FILE_BYTES)
    with pytest.raises(InventoryFileError, match="no inventory file"):
        load_inventory(fifo)
    with pytest.raises(StructureFileError, match="not a regular file"):
        load_structure_file(fifo)


def test_huge_integers_in_files_are_refused(tmp_path):
    (tmp_path / "int.yaml").write_text(
        f"modules: [{{id: a, mass: {'9' * 5000}, inertia: [1, 1, 1], max_thrust: 9}}]\n"
    )
    with pytest.raises(InventoryFileError):
        load_inventory(tmp_path / "int.yaml")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}"\\ab,: '),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(st.text(alphabet='[]{}"\\a'), children, max_size=3)
    ),
    max_leaves=20,
)


def reference_depth(value) -> int:
    if isinstance(value, list):
        return 1 + max((reference_depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((reference_depth(v) for v in value.values()), default=0)
    return 0


@settings(max_examples=150, deadline=None)
@given(json_values, st.booleans())
def test_json_nesting_depth_matches_the_parsed_depth(value, pretty):
    text = json.dumps(value, indent=1 if pretty else None)
    assert json_nesting_depth(text) == reference_depth(value)


# ---------------------------------------------------------------- structure_file confinement


def test_confine_path_accepts_inside_and_refuses_outside_alike(tmp_path):
    allowed = tmp_path / "allowed"
    allowed.mkdir()
    inside = allowed / "plan.json"
    inside.write_text("{}")
    outside_existing = tmp_path / "secret.json"
    outside_existing.write_text("{}")
    assert confine_path(str(inside), [allowed], StructureFileError) == inside.resolve()
    reasons = []
    for path in (outside_existing, tmp_path / "missing.json", allowed / ".." / "secret.json"):
        with pytest.raises(StructureFileError) as caught:
            confine_path(str(path), [allowed], StructureFileError)
        reasons.append(str(caught.value).split(" is not inside ")[1])
    assert len(set(reasons)) == 1 and reasons[0].startswith("an allowed directory")
    (allowed / "link.json").symlink_to(outside_existing)  # a symlink out of the directory
    with pytest.raises(StructureFileError, match="not inside an allowed directory"):
        confine_path(str(allowed / "link.json"), [allowed], StructureFileError)


def test_allowed_directories_resolve_the_package_share(tmp_path):
    share = tmp_path / "modquad_opt"
    assert allowed_directories(["package://modquad_opt", ".", ""], share) == [share, Path(".")]
    assert allowed_directories(["package://modquad_opt/config"], share) == [share / "config"]
    with pytest.raises(Exception, match="only package://modquad_opt"):
        allowed_directories(["package://other_pkg"], share)


# ---------------------------------------------------------------- no -inf layout as a plan

FIVE = tuple(Module(f"m{k}", 1.0 + k, (0.05, 0.05, 0.03), 60.0) for k in range(5))


@pytest.mark.parametrize("method", ["ga1", "ga2"])
def test_ga_shorter_than_a_generation_is_a_failure_with_a_reason(method):
    with pytest.raises(
        NoOverActuatedLayoutError, match="no over-actuated layout.*longer time_limit"
    ) as caught:
        plan(FIVE, PlannerSettings(method=method, seed=1, time_limit=1e-9))
    assert caught.value.stopped_by == "time_limit"


def test_cancelled_before_any_layout_is_a_failure_with_a_reason():
    with pytest.raises(NoOverActuatedLayoutError, match="cancelled") as caught:
        plan(FIVE, PlannerSettings(method="ga2", seed=1), should_stop=lambda: True)
    assert caught.value.stopped_by == "cancelled"


# ---------------------------------------------------------------- the CLI cases of item 6


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"mass": 1e308},
            f"mass must be in \\[{limits.MIN_MODULE_MASS:g}, {limits.MAX_MODULE_MASS:g}\\] kg",
        ),
        (
            {"inertia": [1e200] * 3},
            f"inertia\\[0\\] must be in \\[{limits.MIN_MODULE_INERTIA:g}, "
            f"{limits.MAX_MODULE_INERTIA:g}\\]",
        ),
        ({"mass": 5e-324, "inertia": [5e-324] * 3, "max_thrust": 5e-324}, "must be in"),
    ],
)
def test_cli_extreme_inventories_end_with_a_reason(tmp_path, capsys, overrides, message):
    path = write_inventory(tmp_path / "inv.yaml", [entry(k, **overrides) for k in range(5)])
    code, _, err = run_cli([path, "--quiet"], capsys)
    assert code == 1 and "Traceback" not in err
    assert re.search(message, err), err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--module-size", "1e200"], f"module_size must be in \\[{limits.MIN_MODULE_SIZE:g}, "),
        (["--module-size", "1e-200"], f"module_size must be in \\[{limits.MIN_MODULE_SIZE:g}, "),
        (["--lambda1", "1e300"], re.escape(f"lambda1 must be in [0, {limits.MAX_LAMBDA:g}]")),
        (
            ["--time-limit", "1e300"],
            re.escape(f"time_limit must be in [0, {limits.MAX_TIME_LIMIT:g}]"),
        ),
        (["--plot", "no/such/dir/x.png"], "cannot write no/such/dir/x.png"),
        (["--output", "no/such/dir/x.json"], "cannot write no/such/dir/x.json"),
    ],
)
def test_cli_bad_arguments_end_with_a_reason(capsys, args, message):
    code, _, err = run_cli(["five_equal", "--quiet", "--seed", "1", *args], capsys)
    assert code == 1 and "Traceback" not in err, err
    assert re.search(message, err), err


def test_cli_huge_seed_and_method_are_refused_with_a_short_message(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["five_equal", "--seed", "9" * 100_000])
    assert caught.value.code == 2
    assert len(capsys.readouterr().err) < 2000
    code, _, err = run_cli(["five_equal", "--method", "x" * 100_000], capsys)
    assert code == 1 and len(err) < 400


def test_cli_oversized_and_huge_module_count_files_end_quickly(tmp_path, capsys):
    comments = tmp_path / "comments.yaml"
    with open(comments, "wb") as stream:
        stream.truncate(60 * 1024 * 1024)
    code, _, err = run_cli([comments], capsys)
    assert code == 1 and f"larger than the limit of {MAX_INVENTORY_FILE_BYTES} bytes" in err
    many = tmp_path / "many.yaml"
    row = "  - {id: m, mass: 1, inertia: [1, 1, 1], max_thrust: 9}\n"
    many.write_text(
        "modules:\n" + row * (MAX_INVENTORY_FILE_BYTES // len(row) + 1)
    )  # > 10^3 modules
    code, _, err = run_cli([many], capsys)
    assert code == 1 and "larger than the limit" in err
    few_bytes = tmp_path / "counted.yaml"
    few_bytes.write_text("modules:\n" + row * (MAX_MODULES + 1))
    code, _, err = run_cli([few_bytes], capsys)
    assert code == 1 and f"at most {MAX_MODULES}" in err


def test_structure_file_positions_and_aim_shapes_are_checked(tmp_path):
    result = plan(FIVE, PlannerSettings(seed=3))
    path = save_result(result, tmp_path / "plan.json")
    document = json.loads(path.read_text())
    for key, value in (
        ("aim", [[0] * 4] * 10**4),
        ("aim", "ab"),
        ("module_size", 1e300),
        ("positions", [["x"]]),
        ("lambda2", 1e300),
    ):
        broken = dict(document, **{key: value})
        path.write_text(json.dumps(broken))
        with pytest.raises(StructureError):
            load_structure_file(path)
    assert np.isfinite(result.fitness)


@pytest.mark.parametrize("field", ["module_size", "lambda1", "lambda2", "lambda3", "time_limit"])
@pytest.mark.parametrize("flag", [False, True])
def test_planner_settings_refuse_booleans_for_every_number(field, flag):
    """Catches a planner setting that takes a bool for a number (issue 20: ``time_limit=False``
    read as "no limit", ``lambda1=True`` as 1, ``module_size=True`` as 1 m): each numeric
    field is refused with its name; ``seed`` too, and ``hover_constraint`` is the one bool.
    """
    with pytest.raises(SettingsError, match=f"{field} must be a number, got {flag}"):
        PlannerSettings(**{field: flag}).validated()
    with pytest.raises(SettingsError, match="seed must be an integer"):
        PlannerSettings(seed=flag).validated()
    assert PlannerSettings(hover_constraint=flag).validated().hover_constraint is flag
