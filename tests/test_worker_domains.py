"""The suite under pytest-xdist: every worker on a ROS_DOMAIN_ID of its own (conftest.py at the
repository root), so node tests of different workers never see each other.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent

SAMPLE = """
import os
from pathlib import Path


def test_record_the_domain():
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    Path(__file__).with_name(f"domain_{worker}.txt").write_text(os.environ["ROS_DOMAIN_ID"])
"""


def root_conftest():
    spec = importlib.util.spec_from_file_location("modquad_root_conftest", REPO / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_sample(tmp_path: Path, workers: int, **environment: str) -> dict[str, int]:
    """Run a one-test file on every one of ``workers`` xdist workers (``--dist each``) with the
    repository's root conftest; returns each worker's ROS_DOMAIN_ID.
    """
    pytest.importorskip("xdist")
    shutil.copy(REPO / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_sample.py").write_text(SAMPLE)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "MODQUAD_TEST"))}
    env.pop("ROS_DOMAIN_ID", None)
    env.update(environment)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", str(workers)]
        + ["--dist", "each", "--rootdir", str(tmp_path), str(tmp_path / "test_sample.py")],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return {
        path.stem.removeprefix("domain_"): int(path.read_text())
        for path in tmp_path.glob("domain_*.txt")
    }


@pytest.mark.timeout(120)
def test_each_worker_runs_on_the_base_plus_its_index(tmp_path):
    domains = run_sample(tmp_path, 2, MODQUAD_TEST_DOMAIN_BASE="40", ROS_DOMAIN_ID="40")
    assert domains == {"gw0": 40, "gw1": 41}


def test_a_base_that_leaves_the_valid_domains_is_refused():
    conftest = root_conftest()
    assert conftest.worker_domain_id(231, "gw1", 2) == 232
    with pytest.raises(pytest.UsageError, match="base 232 with 2 workers"):
        conftest.worker_domain_id(232, "gw0", 2)
    with pytest.raises(pytest.UsageError, match="worker id"):
        conftest.worker_domain_id(1, "master", 2)


def test_derived_blocks_tile_the_domains_without_overlap():
    conftest = root_conftest()
    for workers in (1, 2, 3, 4):
        bases = {conftest.derived_base(f"{k:032x}", workers) for k in range(1000)}
        assert min(bases) == 1 and max(bases) + workers - 1 <= 100
        assert all((b - 1) % workers == 0 for b in bases)
