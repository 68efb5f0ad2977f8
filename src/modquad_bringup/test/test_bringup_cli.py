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


def test_json_metrics_of_a_landing_flight(structure_file, tmp_path, capsys):
    """--json writes the metrics of issue 15 with their exact key names; --land-at lands."""
    path = tmp_path / "metrics.json"
    args = [str(structure_file), "--start", "ground", "--duration", "14", "--land-at", "5"]
    assert main([*args, "--json", str(path)]) == 0
    metrics = json.loads(path.read_text())
    assert list(metrics) == [
        "lift_off_time_s",
        "position_rms_m",
        "attitude_rms_rad",
        "max_attitude_error_rad",
        "over_limit_samples",
        "statuses",
        "phases",
        "governor_min_scale",
        "touchdown_speed_mps",
    ]
    assert 0.0 < metrics["lift_off_time_s"] < 1.0
    assert metrics["over_limit_samples"] == 0
    assert set(metrics["phases"]) == {"takeoff", "flight", "landing", "landed"}
    assert sum(metrics["phases"].values()) == sum(metrics["statuses"].values()) == 1401
    assert 0.0 < metrics["touchdown_speed_mps"] <= 0.3
    assert metrics["governor_min_scale"] == 1.0
    assert "touchdown" in capsys.readouterr().out


def test_json_nulls_when_there_is_no_lift_off_or_touchdown(structure_file, tmp_path):
    path = tmp_path / "metrics.json"
    assert main([str(structure_file), "--duration", "0.5", "--json", str(path)]) == 0
    metrics = json.loads(path.read_text())  # started in the air: no lift-off, no touchdown
    assert metrics["lift_off_time_s"] is None and metrics["touchdown_speed_mps"] is None


def test_regime_sets_the_study_flight_and_refuses_what_it_sets(structure_file, capsys):
    assert main([str(structure_file), "--regime", "d2", "--duration", "6"]) == 0
    out = capsys.readouterr().out
    assert "regime d2 (six_dof)" in out and "lift-off" in out
    assert main([str(structure_file), "--regime", "d2", "--allocation", "min_norm"]) == 1
    assert "--regime d2 sets --allocation itself" in capsys.readouterr().err


def test_attitude_sinusoids_wind_and_payload_options(structure_file, tmp_path, capsys):
    args = [
        str(structure_file),
        "--trajectory",
        "six_dof",
        "--attitude-amplitude",
        "20",
        "20",
        "40",
        "--attitude-period",
        "2",
        "2.5",
        "3",
        "--duration",
        "3",
        "--no-noise",
        "--wind-force",
        "2",
        "0",
        "0",
        "--payload-mass",
        "1",
        "--payload-time",
        "1",
        "--integral-limit",
        "0.5",
    ]
    assert main(args) == 0
    attitude = _figure(capsys.readouterr().out, "attitude RMS")
    assert main(args[:3] + ["--duration", "3", "--no-noise"]) == 0
    assert attitude > 3 * _figure(capsys.readouterr().out, "attitude RMS")  # 20 deg vs 5 deg
    assert main([str(structure_file), "--attitude-amplitude", "1", "1", "1"]) == 1
    assert "six_dof" in capsys.readouterr().err
