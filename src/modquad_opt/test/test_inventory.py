"""Inventory validation: every bad input gets its named error."""

import math

import pytest

from modquad_common.errors import (
    DuplicateModuleIdError,
    InvalidModuleError,
    InventoryFileError,
    TooFewModulesError,
    TooManyModulesError,
)
from modquad_common.inventory import (
    load_inventory,
    MAX_MODULES,
    Module,
    modules_from_dicts,
    shipped_inventory_names,
)
from modquad_common.module_model import FRAME_MASS, module_inertia


def entry(k, mass=2.0, inertia=(0.05, 0.05, 0.03), max_thrust=60.0):
    return {"id": f"m{k}", "mass": mass, "inertia": list(inertia), "max_thrust": max_thrust}


def test_shipped_inventories_load():
    assert {"five_equal", "case1", "case2"} <= set(shipped_inventory_names())
    sizes = {name: len(load_inventory(name)) for name in ("five_equal", "case1", "case2")}
    assert sizes == {"five_equal": 5, "case1": 30, "case2": 37}
    masses = [m.mass for m in load_inventory("case1")]
    assert 1.0 <= min(masses) and max(masses) <= 5.5 and max(masses) - min(masses) > 2.0


def test_module_model_inertia():
    size = 0.4
    bare = module_inertia(FRAME_MASS, size)
    assert bare == pytest.approx((FRAME_MASS * size * size / 6,) * 3)
    heavy = module_inertia(5.5, size)
    assert heavy[0] == heavy[1] > bare[0] and heavy[2] > bare[2]
    assert heavy[0] - bare[0] == pytest.approx(4.5 * (0.2**2 / 12 + 0.2**2))


@pytest.mark.parametrize(
    "entries, error, match",
    [
        ([], TooFewModulesError, "empty"),
        ([entry(0), entry(1)], TooFewModulesError, "over-actuated"),
        ([entry(0), entry(1), entry(1)], DuplicateModuleIdError, "duplicate module id 'm1'"),
        (
            [entry(0), entry(1), entry(2, mass=0.0)],
            InvalidModuleError,
            r"mass must be in \[0.001, 1000\] kg",
        ),
        (
            [entry(0), entry(1), entry(2, mass=-1)],
            InvalidModuleError,
            r"mass must be in \[0.001, 1000\] kg",
        ),
        ([entry(0), entry(1), entry(2, mass=math.nan)], InvalidModuleError, "mass must be finite"),
        ([entry(0), entry(1), entry(2, mass=math.inf)], InvalidModuleError, "mass must be finite"),
        (
            [entry(0), entry(1), entry(2, inertia=(0.1, 0.0, 0.1))],
            InvalidModuleError,
            r"inertia\[1\] must be in \[1e-09, 10000\] kg m\^2",
        ),
        (
            [entry(0), entry(1), entry(2, inertia=(0.1, 0.1, math.nan))],
            InvalidModuleError,
            r"inertia\[2\] must be finite",
        ),
        (
            [entry(0), entry(1), entry(2, inertia=(0.1, 0.1))],
            InvalidModuleError,
            "3 principal moments",
        ),
        (
            [entry(0), entry(1), entry(2, max_thrust=-1.0)],
            InvalidModuleError,
            r"max_thrust must be in \[0.001, 100000\] N",
        ),
        ([entry(1), entry(2), entry(3, max_thrust=0.0)], TooFewModulesError, "2 actuated"),
        (
            [entry(0), entry(1), entry(2, max_thrust=math.inf)],
            InvalidModuleError,
            "max_thrust must be finite",
        ),
        ([entry(0), entry(1), entry(2, mass="heavy")], InvalidModuleError, "must be a number"),
        (
            [entry(k) for k in range(MAX_MODULES + 1)],
            TooManyModulesError,
            f"at most {MAX_MODULES}",
        ),
        (
            [entry(0), entry(1), {"id": "x", "mass": 1.0}],
            InventoryFileError,
            "lacks inertia, max_thrust",
        ),
    ],
)
def test_bad_inventories_are_named(entries, error, match):
    with pytest.raises(error, match=match):
        modules_from_dicts(entries)


def test_file_errors(tmp_path):
    with pytest.raises(InventoryFileError, match="no inventory file"):
        load_inventory(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("modules: [ {id: a, mass: 1\n")
    with pytest.raises(InventoryFileError, match="not valid YAML"):
        load_inventory(bad)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("- just a list\n")
    with pytest.raises(InventoryFileError, match="'modules' list"):
        load_inventory(wrong)
    empty = tmp_path / "empty.yaml"
    empty.write_text("modules: []\n")
    with pytest.raises(TooFewModulesError, match="empty"):
        load_inventory(empty)


def test_valid_module_values():
    (m,) = [Module("a", 2.0, (0.1, 0.1, 0.2), 50.0)]
    ok = modules_from_dicts(
        [{"id": "7", "mass": 2, "inertia": [0.1, 0.1, 0.2], "max_thrust": 50}]
        + [entry(1), entry(2)]
    )
    assert ok[0].id == "7" and ok[0].mass == 2.0 and m.inertia == (0.1, 0.1, 0.2)
