"""Repository-wide pytest set-up: a ROS_DOMAIN_ID per pytest-xdist worker.

Under ``pytest -n N`` (ros2_ws/run_tests.sh runs the suite so) worker ``gwK`` runs on domain
``base + K``: the nodes one worker's tests start and talk to never see another worker's, whose
tests use the same node and topic names. The base is ``MODQUAD_TEST_DOMAIN_BASE`` (run_tests.sh
exports it with a block of N free domains for the run), else the ``ROS_DOMAIN_ID`` the run was
started with, else one derived from the run's xdist id. Without xdist nothing changes: the run
keeps its one ROS_DOMAIN_ID (tests/conftest.py). The domain is set in this process's environment
before any test starts rclpy or a node, so every process a test starts inherits it.
"""

from __future__ import annotations

import os
import re

import pytest

#: Largest ROS_DOMAIN_ID whose DDS ports fit in 16 bits (7400 + 250 * 232 + ...).
MAX_DOMAIN_ID = 232
#: Domains 1..100 are valid on Linux for any participant count (0 is other ROS users' default).
DERIVED_DOMAINS = range(1, 101)


def worker_domain_id(base: int, worker: str, workers: int) -> int:
    """The domain of xdist worker ``worker`` ("gw0", "gw1", ...) of ``workers``: base + K."""
    match = re.fullmatch(r"gw(\d+)", worker)
    if not match:
        raise pytest.UsageError(f"unexpected pytest-xdist worker id {worker!r}")
    index = int(match.group(1))
    if not 0 <= index < workers:
        raise pytest.UsageError(f"worker {worker} of {workers}")
    if not 0 <= base or base + workers - 1 > MAX_DOMAIN_ID:
        raise pytest.UsageError(
            f"ROS_DOMAIN_ID base {base} with {workers} workers leaves 0..{MAX_DOMAIN_ID}"
        )
    return base + index


def derived_base(run_id: str, workers: int) -> int:
    """A base for a run without one: an aligned block of ``workers`` domains in 1..100 chosen
    by the run's id (two runs then share either all their domains or none).
    """
    blocks = len(DERIVED_DOMAINS) // workers
    return DERIVED_DOMAINS.start + (int(run_id, 16) % blocks) * workers


def pytest_configure(config: pytest.Config) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is None:
        return
    workers = int(os.environ["PYTEST_XDIST_WORKER_COUNT"])
    given = os.environ.get("MODQUAD_TEST_DOMAIN_BASE") or os.environ.get("ROS_DOMAIN_ID")
    if given:
        base = int(given)
    else:
        base = derived_base(os.environ["PYTEST_XDIST_TESTRUNUID"], workers)
    os.environ["ROS_DOMAIN_ID"] = str(worker_domain_id(base, worker, workers))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist, the test modules that hold a ``slow`` test go first (otherwise in collection
    order): the longest units of work start at once instead of leaving one worker busy alone at
    the end of the run.
    """
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return
    slow = {_module(item) for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: _module(item) not in slow)


def _module(item: pytest.Item) -> str:
    return item.nodeid.partition("::")[0]
