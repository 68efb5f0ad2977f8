"""modquad-plan: outputs, and a clear error (never a traceback, exit != 0) for bad input."""

import json
import math

import numpy as np
import pytest
import yaml

from modquad_common.bounded_reader import MAX_STRUCTURE_FILE_BYTES
from modquad_common.inventory import load_inventory, MAX_MODULES
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_opt.cli import main
from modquad_opt.model.fitness import evaluate_cells, FitnessModel
from modquad_opt.planner import plan_result_for, PlannerSettings
from modquad_opt.structure_file import (
    load_structure_file,
    MAX_CELLS_HISTORY,
    save_result,
    StructureFileError,
)


def write_inventory(path, masses, **overrides):
    modules = [
        {"id": f"m{k}", "mass": m, "inertia": [0.05, 0.05, 0.03], "max_thrust": 60.0}
        for k, m in enumerate(masses)
    ]
    for key, value in overrides.items():
        modules[-1][key] = value
    path.write_text(yaml.safe_dump({"modules": modules}))
    return path


def test_exhaustive_five_equal_writes_json_and_yaml(tmp_path, capsys):
    out_json = tmp_path / "plan.json"
    assert (
        main(
            [
                "five_equal",
                "--method",
                "exhaustive",
                "--seed",
                "1",
                "--output",
                str(out_json),
                "--quiet",
            ]
        )
        == 0
    )
    document = json.loads(out_json.read_text())
    for key in (
        "modules",
        "aim",
        "cells",
        "positions",
        "fitness",
        "condition_number",
        "smallest_singular_value",
        "total_inertia",
        "lambda1",
        "lambda2",
        "module_size",
        "method",
        "seed",
        "evaluations",
        "wall_time",
        "best_fitness_per_generation",
        "hover_thrust_margin",
    ):
        assert key in document
    assert document["method"] == "exhaustive" and document["seed"] == 1
    structure, _ = load_structure_file(out_json)
    # the plus shape: one module with four neighbours
    assert sorted(int(np.count_nonzero(row)) for row in structure.aim) == [1, 1, 1, 1, 4]
    model = FitnessModel.from_modules(load_inventory("five_equal"))
    assert document["fitness"] == pytest.approx(
        evaluate_cells(structure.cells, model).fitness[0], rel=1e-12
    )
    assert "layout" in capsys.readouterr().out
    out_yaml = tmp_path / "plan.yaml"
    assert (
        main(
            [
                "five_equal",
                "--method",
                "exhaustive",
                "--seed",
                "1",
                "--output",
                str(out_yaml),
                "--quiet",
            ]
        )
        == 0
    )
    again, doc_yaml = load_structure_file(out_yaml)
    np.testing.assert_array_equal(again.aim, structure.aim)
    assert math.isclose(doc_yaml["fitness"], document["fitness"])


def test_plot_is_written(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "plan.png"
    assert main(["five_equal", "--method", "exhaustive", "--plot", str(png), "--quiet"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    "masses, overrides, message",
    [
        ([], {}, "empty"),
        ([2.0, 2.0], {}, "cannot be over-actuated|can be over-actuated"),
        ([2.0, 2.0, math.nan], {}, "mass must be finite"),
        ([2.0, 2.0, -3.0], {}, r"mass must be in \[0.001, 1000\] kg"),
        (
            [2.0, 2.0, 2.0],
            {"inertia": [0.1, -0.1, 0.1]},
            r"inertia\[1\] must be in \[1e-09, 10000\] kg m\^2",
        ),
        ([2.0, 2.0, 2.0], {"max_thrust": math.inf}, "max_thrust must be finite"),
        ([2.0, 2.0, 2.0], {"id": "m0"}, "duplicate module id"),
        ([2.0] * (MAX_MODULES + 1), {}, f"at most {MAX_MODULES}"),
    ],
)
def test_bad_inventory_gives_one_line_error(tmp_path, capsys, masses, overrides, message):
    path = (
        write_inventory(tmp_path / "inv.yaml", masses, **overrides)
        if masses
        else tmp_path / "inv.yaml"
    )
    if not masses:
        path.write_text("modules: []\n")
    assert main([str(path), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("modquad-plan: error:")
    assert __import__("re").search(message, err)


def test_missing_file_malformed_yaml_unknown_method(tmp_path, capsys):
    assert main([str(tmp_path / "nope.yaml")]) == 1
    assert "no inventory file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("modules: [\n")
    assert main([str(bad)]) == 1
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["five_equal", "--method", "annealing"]) == 1
    assert "unknown method 'annealing'" in capsys.readouterr().err
    assert main(["five_equal", "--module-size", "-1"]) == 1
    assert "module_size" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["five_equal", "--lambda1", "nan"])
    assert exit_info.value.code == 2


def test_structure_file_errors(tmp_path):
    with pytest.raises(StructureFileError, match="cannot read"):
        load_structure_file(tmp_path / "none.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(StructureFileError, match="not valid JSON"):
        load_structure_file(broken)
    partial = tmp_path / "partial.yaml"
    partial.write_text("modules: []\n")
    with pytest.raises(StructureFileError, match="missing aim, module_size"):
        load_structure_file(partial)


def test_non_text_and_bad_weights_are_named_errors(tmp_path, capsys):
    binary = tmp_path / "random.yaml"
    binary.write_bytes(bytes(range(128, 256)) * 4)
    assert main([str(binary)]) == 1
    assert "not a UTF-8 text file" in capsys.readouterr().err
    with pytest.raises(StructureFileError, match="not a UTF-8 text file"):
        load_structure_file(binary)
    out = tmp_path / "plan.yaml"
    assert main(["five_equal", "--method", "exhaustive", "--output", str(out), "--quiet"]) == 0
    document = yaml.safe_load(out.read_text())
    for bad in ("abc", None, -1.0, float("nan")):
        document["lambda1"] = bad
        out.write_text(yaml.safe_dump(document))
        with pytest.raises(
            StructureFileError,
            match=r"lambda1 must be (a number|a finite number|finite|in \[0, 1e\+06\])",
        ):
            load_structure_file(out)


def test_exhaustive_cut_short_says_it_is_not_the_optimum(tmp_path, capsys):
    masses = [1.0 + 0.37 * k for k in range(10)]
    path = write_inventory(tmp_path / "ten.yaml", masses)
    assert (
        main(
            [
                str(path),
                "--method",
                "exhaustive",
                "--time-limit",
                "0.5",
                "--quiet",
                "--no-hover-constraint",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "stopped by time_limit" in out and "not the proven optimum" in out


def test_a_long_history_at_n_150_still_loads_with_from(tmp_path):
    """Issue 17, item 4: cells of every generation made a plan at n = 150 4.4 MB, over the 4 MiB
    a structure file may have; the file keeps the layouts where the best changed, thinned.
    """
    modules = random_inventory(150, np.random.default_rng(2), 0.4)
    rng = np.random.default_rng(3)
    history = tuple(random_layout(150, rng) for _ in range(1150))  # the best changes every time
    structure = FlightStructure(modules, history[-1], 0.4)
    result = plan_result_for(
        structure,
        PlannerSettings(seed=1),
        1,
        evaluations=1,
        generations=len(history),
        wall_time=1.0,
        stopped_by="converged",
        best_fitness_history=tuple(float(k) for k in range(len(history))),
        best_cells_history=history,
    )
    path = save_result(result, tmp_path / "big.json")
    assert path.stat().st_size < MAX_STRUCTURE_FILE_BYTES / 4
    document = json.loads(path.read_text())
    assert len(document["best_fitness_per_generation"]) == len(history)
    kept = document["best_cells_generations"]
    assert kept[0] == 0 and kept[-1] == len(history) - 1 and len(kept) <= MAX_CELLS_HISTORY
    assert document["best_cells_per_generation"][-1] == history[-1].tolist()
    # what --from reads
    loaded, _ = load_structure_file(path)
    np.testing.assert_array_equal(loaded.aim, structure.aim)


def test_exact_method_prints_its_certificate(capsys):
    assert main(["five_equal", "--method", "exact", "--seed", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "certified optimum (branch-and-bound complete: gap 0)" in out
    assert " nodes, " in out
