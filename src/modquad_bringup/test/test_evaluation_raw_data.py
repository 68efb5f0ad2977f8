"""The study's raw data (issue 18): flights.csv / structures.csv with their JSON Schemas
round-trip every figure exactly, and the summary statistics computed from the rows rank failed
structures worst, give the correlation without them, and apply the "not resolved" rule.
"""

import json
import math

import numpy as np
import pytest

from modquad_bringup.evaluation import study
from modquad_bringup.evaluation.flight_metrics import EnergySplit, FlightFigures
from modquad_bringup.evaluation.raw_data import read_flights, write_raw_data, write_study_inputs
from modquad_bringup.evaluation.uncertainty import (
    correlate,
    correlation_text,
    regime_matrix,
    without_failed_text,
)
from modquad_common.inventory import Module
from modquad_common.structure import FlightStructure

pytestmark = pytest.mark.timeout(120)


def _figures(energy, attitude, outcome="ok", lift_off=0.4):
    return FlightFigures(
        energy=EnergySplit(100.0, energy * 100.0, 90.0 * energy, 10.0 * energy),
        position_rms_all=0.3,
        position_rms=0.02 + 1e-3 * energy,
        attitude_rms=attitude,
        saturated_samples=3,
        takeoff=5.0,
        lift_off_time=lift_off,
        over_limit_samples=0,
        governor_min_scale=1.0,
        outcome=outcome,
    )


def _sampled(label, fitness, seed, generation):
    modules = tuple(Module(f"m{k}", 1.0 + k, (0.01, 0.01, 0.02), 60.0) for k in range(4))
    cells = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    return study.SampledStructure(
        label,
        f"GA1 seed {seed}",
        FlightStructure(modules, cells, 0.4),
        fitness,
        seed,
        generation,
    )


def test_raw_data_round_trip_and_statistics(tmp_path):
    flown = [
        _sampled("s1 G(1)", -300.0, 1, 1),
        _sampled("s1 G(10)", -200.0, 1, 10),
        _sampled("s1 G(20) last", -190.0, 1, 20),
        _sampled("s2 G(1)", -250.0, 2, 1),
        _sampled("s2 G(10) last", -195.0, 2, 10),
    ]
    regime = study.REGIMES[0]
    # energy falls with fitness; structure 0 never lifted in its second seed
    figures = [
        [_figures(10.0, 0.1), _figures(10.1, 0.1, "never lifted", None)],
        [_figures(8.0, 0.1), _figures(8.1, 0.1)],
        [_figures(7.0, 0.1), _figures(7.1, 0.1)],
        [_figures(9.0, 0.1), _figures(9.1, 0.1)],
        [_figures(7.5, 0.1), _figures(7.6, 0.1)],
    ]
    result = study.RegimeResult(regime, (0, 1), figures, {}, 1.0)
    flights_csv, structures_csv = write_raw_data(tmp_path, flown, 5, [result], 30.0, 5.0)
    schema = json.loads(flights_csv.with_suffix(".schema.json").read_text())
    assert schema["$schema"].endswith("2020-12/schema")
    flights, structures = read_flights(tmp_path)
    assert len(flights) == 10 and len(structures) == 5
    assert set(flights[0]) == set(schema["properties"])
    row = next(r for r in flights if r["structure"] == "s1 G(1)" and r["noise_seed"] == 1)
    assert row["outcome"] == "never lifted" and row["lift_off_time"] is None
    assert row["energy_integral"] == figures[0][1].energy.total_integral  # exact round trip
    assert [r["in_paper_span"] for r in structures] == [False, True, True, False, True]
    assert json.loads(structures[0]["cells"]) == [[0, 0], [1, 0], [0, 1], [1, 1]]

    labels = [r["structure"] for r in structures]
    metric, failed = regime_matrix(flights, "a", labels, "energy_integral")
    assert metric.shape == (5, 2) and failed.tolist() == [True, False, False, False, False]
    fitness = [r["fitness"] for r in structures]
    c = correlate(fitness, metric, failed, "test")
    # the failed one (worst fitness) ranked worst: the order is still perfect, rho = -1
    assert c.rho == pytest.approx(-1.0) and c.failed == 1
    # without it: 4 structures, still -1, exact p = 2/24
    interval, test = c.without_failed
    assert interval.estimate == pytest.approx(-1.0)
    assert test.exact and test.p_value == pytest.approx(2 / 24)
    assert "-1" in without_failed_text(c) and "exact" in correlation_text(c)
    # attitude RMS is the same for every structure: not resolved
    attitude, _ = regime_matrix(flights, "a", labels, "attitude_rms")
    flat = correlate(fitness, attitude, failed, "flat")
    assert not flat.resolution.resolved
    assert correlation_text(flat).startswith("not resolved")
    # a failed structure with the best fitness breaks the order: rho is no longer -1
    failed_best = np.array([False, False, True, False, False])
    assert correlate(fitness, metric, failed_best, "best failed").rho > -1.0 + 1e-9
    assert math.isnan(correlate(fitness[:2], metric[:2], [False, False], "two").rho)


def test_study_inputs_name_the_plan_and_the_regimes(tmp_path):
    from modquad_bringup.evaluation.reproduce import QUICK

    regime = study.REGIMES[1]
    result = study.RegimeResult(regime, (0, 1), [[_figures(1.0, 0.1)] * 2], {}, 1.0)
    path = write_study_inputs(tmp_path, QUICK, [result], 5.0)
    inputs = json.loads(path.read_text())
    assert inputs["plan"]["noise_seeds"] == list(QUICK.noise_seeds)
    assert inputs["plan"]["table_ga_seeds"] == list(QUICK.table_ga_seeds)
    (entry,) = inputs["regimes"]
    assert entry["key"] == "b" and entry["trajectory"]["type"] == "SixDof"
    assert entry["trajectory"]["roll_amplitude"] == pytest.approx(math.radians(20.0))
    assert entry["noise_seeds"] == [0, 1] and inputs["takeoff_window"] == 5.0
