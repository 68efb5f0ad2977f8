"""modquad-fly reads its file once, through the bounded reader (issue 16 item 4).

A structure file or an inventory is read within the limits of
:mod:`modquad_common.bounded_reader` before it is parsed: deep nesting, oversized files, FIFOs
and devices end in one ``modquad-fly: error:`` line and exit 1, never a traceback, a hang or an
unbounded parse (the issue's 1.4 MB YAML took 67 s and 490 MB through an unbounded
``yaml.safe_load``: here the size bound refuses it before any parsing).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml

from modquad_bringup import runner_cli
from modquad_bringup.runner_cli import main
from modquad_common import bounded_reader
from modquad_common.bounded_reader import (
    MAX_INVENTORY_FILE_BYTES,
    MAX_NESTING_DEPTH,
    MAX_STRUCTURE_FILE_BYTES,
)
from modquad_common.inventory import load_inventory, module_to_dict
from modquad_common.structure import FlightStructure
from modquad_opt import structure_file

PLUS = [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]]


def plus_document() -> dict:
    structure = FlightStructure(load_inventory("five_equal"), PLUS, 0.4)
    return {
        "modules": [module_to_dict(m) for m in structure.modules],
        "aim": structure.aim.tolist(),
        "module_size": 0.4,
    }


def refused(capsys, argv) -> str:
    assert main(argv) == 1
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("modquad-fly: error:"), err
    return lines[0]


def test_item4_deep_nesting_is_refused_by_the_bound(tmp_path, capsys):
    depth = MAX_NESTING_DEPTH * 300  # the 5000 nested '['
    for suffix in (".yaml", ".json"):
        path = tmp_path / f"deep{suffix}"
        path.write_text("[" * depth + "]" * depth)
        line = refused(capsys, [str(path)])  # libyaml has a flow-depth limit of its own
        assert f"deeper than {MAX_NESTING_DEPTH}" in line or "flow level" in line


def test_item4_an_inventory_above_its_bound_is_refused_before_it_is_planned(tmp_path, capsys):
    module = module_to_dict(load_inventory("five_equal")[0])
    entries = [
        dict(module, id=f"m{k}", inertia=list(module["inertia"]))  # no YAML aliases
        for k in range(MAX_INVENTORY_FILE_BYTES // 60)
    ]
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump({"modules": entries}, default_flow_style=None))
    assert MAX_INVENTORY_FILE_BYTES < path.stat().st_size <= MAX_STRUCTURE_FILE_BYTES
    assert "larger than the inventory limit" in refused(capsys, [str(path)])


def test_item4_a_file_above_the_structure_bound_is_not_parsed(tmp_path, capsys, monkeypatch):
    path = tmp_path / "huge.json"
    document = plus_document()
    document["padding"] = "x" * MAX_STRUCTURE_FILE_BYTES
    path.write_text(json.dumps(document))
    parsed = []
    monkeypatch.setattr(structure_file, "load_json", lambda *a: parsed.append(a))
    assert "larger than the limit" in refused(capsys, [str(path)])
    assert parsed == []


def test_item4_the_file_is_read_once(tmp_path, capsys, monkeypatch):
    path = tmp_path / "plus.yaml"
    path.write_text(yaml.safe_dump(plus_document()))
    reads = []
    original = bounded_reader.read_text

    def counting(*args, **kwargs):
        reads.append(args[0])
        return original(*args, **kwargs)

    monkeypatch.setattr(structure_file, "read_text", counting)
    assert main([str(path), "--duration", "0.1", "--no-noise"]) == 0
    assert reads == [path]


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_item4_what_is_not_a_regular_file_is_refused_without_blocking(tmp_path, capsys, kind):
    path = tmp_path / f"{kind}.yaml"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")
    else:
        path.mkdir()
    assert "not a regular file" in refused(capsys, [str(path)])


def test_item4_bad_numbers_in_the_file_are_one_line(tmp_path, capsys):
    document = plus_document()
    text = json.dumps(document).replace('"mass": 2.0', '"mass": ' + "9" * 5000, 1)
    path = tmp_path / "digits.json"
    path.write_text(text)
    assert '"mass": 9999' in text
    assert "digits" in refused(capsys, [str(path)])


def test_item4_an_inventory_file_still_flies(tmp_path, capsys):
    path = tmp_path / "inventory.yaml"
    path.write_text(yaml.safe_dump({"modules": plus_document()["modules"]}))
    assert main([str(path), "--duration", "0.1", "--no-noise"]) == 0
    assert "planned (default optimizer" in capsys.readouterr().out
    assert Path(runner_cli.__file__).name == "runner_cli.py"
