"""The study on a Dask LocalCluster (issue 18): the flights and Fig. 7's tasks give results
bit-identical to the local run (every task is a seeded pure function; results come back in
task order). Dask distributed is the optional extra ros2_ws/requirements-cluster.txt: without
it this module is skipped (the default setup does not install it).
"""

import numpy as np
import pytest

from modquad_bringup.evaluation import study
from modquad_bringup.evaluation.scheduling import (
    dask_scheduler,
    parse_scheduler,
    SchedulerError,
)
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure

pytest.importorskip("distributed")


def test_scheduler_strings():
    assert parse_scheduler("local:3") == ("local", 3)
    assert parse_scheduler("tcp://10.0.0.1:8786") == ("address", "tcp://10.0.0.1:8786")
    for bad in ("local:0", "local:x", "cluster"):
        with pytest.raises(SchedulerError):
            parse_scheduler(bad)


@pytest.mark.timeout(600)
def test_local_cluster_is_bit_identical_to_local_processes():
    modules = load_inventory("case1")
    structures = [
        FlightStructure(tuple(modules), np.array([[i % 6, i // 6] for i in range(30)]), 0.4),
        FlightStructure(tuple(modules), np.array([[i % 5, i // 5] for i in range(30)]), 0.4),
    ]
    regime = next(r for r in study.available_regimes()[0] if r.key == "b")
    local = study.fly_regime(regime, structures, (0, 1), 6.0, (0,), jobs=1)
    local_rows, _ = study.optimality((4,), lambda n: 1, lambda n: 1, jobs=1)
    with dask_scheduler("local:2") as scheduler:
        assert scheduler.workers == 2
        remote = study.fly_regime(regime, structures, (0, 1), 6.0, (0,), jobs=scheduler)
        remote_rows, _ = study.optimality((4,), lambda n: 1, lambda n: 1, jobs=scheduler)
    # frozen dataclasses of floats: == is bit equality (no nan among these figures)
    assert remote.figures == local.figures
    for name in ("times", "position_error", "attitude_error", "energy_above_hover"):
        assert np.array_equal(getattr(remote.traces[0], name), getattr(local.traces[0], name))
    # planning times differ run to run; the plans' gaps must not
    assert [r.gaps for r in remote_rows] == [r.gaps for r in local_rows]
