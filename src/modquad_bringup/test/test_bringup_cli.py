"""modquad-fly (ROS-free closed loop on the command line)."""

import json

import numpy as np
import pytest

from modquad_bringup.runner_cli import main
from modquad_common.inventory import load_inventory, module_to_dict
from modquad_common.structure import FlightStructure

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture
def structure_file(tmp_path):
    structure = FlightStructure(load_inventory("five_equal"), PLUS, 0.4)
    document = {
        "modules": [module_to_dict(m) for m in structure.modules],
        "aim": structure.aim.tolist(),
        "module_size": 0.4,
        "positions": structure.positions.tolist(),
    }
    path = tmp_path / "plus.json"
    path.write_text(json.dumps(document))
    return path


def _figure(output: str, label: str) -> float:
    line = next(line for line in output.splitlines() if line.startswith(label))
    return float(line.split()[2])


def test_flies_a_structure_file(structure_file, capsys):
    assert (
        main([str(structure_file), "--trajectory", "circle", "--duration", "5", "--no-noise"]) == 0
    )
    out = capsys.readouterr().out
    assert "5 modules, 10.000 kg" in out
    assert 0 < _figure(out, "position RMS") < 0.01
    energy = _figure(out, "thrust energy")
    # 501 samples near hover: sum |T|^2 ~ 501 * 5 * (2 * 9.81)^2
    assert energy == pytest.approx(501 * 5 * (2 * 9.81) ** 2, rel=0.01)


def test_same_seed_same_figures(structure_file, capsys):
    assert main([str(structure_file), "--duration", "2", "--seed", "4"]) == 0
    first = capsys.readouterr().out
    assert main([str(structure_file), "--duration", "2", "--seed", "4"]) == 0
    assert capsys.readouterr().out == first


def test_bad_input_is_one_line_and_status_1(tmp_path, capsys):
    assert main([str(tmp_path / "missing.yaml")]) == 1
    assert "missing.yaml" in capsys.readouterr().err
    line = tmp_path / "line.json"
    modules = [module_to_dict(m) for m in load_inventory("five_equal")]
    aim = [[2, 0, 0, 0], [3, 0, 1, 0], [4, 0, 2, 0], [5, 0, 3, 0], [0, 0, 4, 0]]
    line.write_text(json.dumps({"modules": modules, "aim": aim, "module_size": 0.4}))
    assert main([str(line)]) == 1
    assert "collinear" in capsys.readouterr().err


def test_faults_and_control_settings_on_the_command_line(structure_file, capsys):
    args = [
        str(structure_file),
        "--duration",
        "1",
        "--no-noise",
        "--fault",
        "m2:0.5:dead",
        "--gain-mode",
        "fixed",
        "--nominal-mass",
        "10",
        "--nominal-inertia",
        "0.5",
        "0.5",
        "1.0",
        "--feedforward-model",
        "nominal",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "faults           m2 dead from 0.500 s" in out
    assert "allocation       ok 101" in out
    assert (
        main(
            [
                str(structure_file),
                "--duration",
                "1",
                "--allocation",
                "min_norm",
                "--max-thrust-scale",
                "0.2",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert _figure(out, "over limit") > 0  # 12 N per module cannot carry 20 N: min_norm clips


@pytest.mark.parametrize(
    "args, reason",
    [
        (["--fault", "m2:0.5:broken"], "fault kind"),
        (["--fault", "m9:0.5:dead"], "m9"),
        (["--fault", "m2:1e300:dead"], "MAX_FAULT_TIME"),
        (["--max-thrust-scale", "1.5"], "max-thrust-scale"),
        (["--nominal-mass", "-1", "--gain-mode", "fixed"], "nominal_mass"),
    ],
)
def test_bad_settings_are_a_one_line_error(structure_file, capsys, args, reason):
    assert main([str(structure_file), "--duration", "0.1", *args]) == 1
    assert reason in capsys.readouterr().err
