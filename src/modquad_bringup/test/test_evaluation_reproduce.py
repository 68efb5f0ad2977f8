"""The CI smoke test of the evaluation (issue 10): ``reproduce --quick`` writes docs/results.md
with every section and complete tables, and its PNG figures.
"""

import json
import os
import re
import subprocess
import sys

import pytest

from modquad_bringup.evaluation import study

#: Bound of the quick run (s): 1-3 min on 2 idle cores, several times that on a loaded machine.
QUICK_TIMEOUT = 1800

SECTIONS = (
    "## Summary",
    "**Conclusions**",
    "## Design of the flight study",
    "## Fig. 3",
    "## Fig. 5",
    "## Table I: the structures",
    "### Regime a",
    "### Regime b",
    "## Replication across GA runs",
    "## Beyond the paper: fault tolerance",
    "## Beyond the paper: does an objective",
    "## Fig. 7",
    "## How this differs from the paper",
)


def table_rows(text):
    """Markdown tables as lists of rows of cells (header and separator excluded)."""
    tables, current = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = {"header": cells, "rows": []}
                tables.append(current)
            elif not set("".join(cells)) <= set("-"):
                current["rows"].append(cells)
        else:
            current = None
    return tables


@pytest.mark.slow
@pytest.mark.timeout(QUICK_TIMEOUT + 60)  # the subprocess has its own bound below
def test_quick_reproduce_writes_a_complete_document(tmp_path):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "modquad_bringup.evaluation.reproduce",
            "--quick",
            "--output-dir",
            str(tmp_path),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=QUICK_TIMEOUT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    text = (tmp_path / "results.md").read_text()
    for section in SECTIONS:
        assert section in text, section
    tables = table_rows(text)
    assert len(tables) >= 8
    for table in tables:
        assert table["rows"], table["header"]
        for row in table["rows"]:
            assert len(row) == len(table["header"]), (table["header"], row)
            assert all(cell != "" for cell in row), (table["header"], row)
    # every figure the document links exists and is a PNG
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(links) >= 5
    for link in links:
        data = (tmp_path / link).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", link
    # the summary comes first, and its numbers come from the raw data written beside it
    assert text.index("## Summary") < text.index("## Design of the flight study")
    flights = (tmp_path / "results" / "flights.csv").read_text().splitlines()
    header = flights[0].split(",")
    schema = json.loads((tmp_path / "results" / "flights.schema.json").read_text())
    assert header == schema["required"]
    regimes, _ = study.available_regimes()
    structures = (tmp_path / "results" / "structures.csv").read_text().splitlines()
    assert len(flights) - 1 == len(regimes) * (len(structures) - 1) * 2  # 2 noise seeds
    assert "Fig. 7 (n = 4..7)" in done.stderr and "n = 4..9" not in done.stderr
    # seeds and the run's own wall time are printed
    assert "noise seeds [0, 1]" in text and "Wall time of the run" in text
    # Table I spans the paper's fitness range
    ratio = float(re.search(r"worst/best fitness ratio is \*\*([0-9.]+)\*\*", text).group(1))
    assert ratio >= study.PAPER_FITNESS_RATIO
    # regimes c and d are either flown or said to be left out, never silently missing
    regimes, missing = study.available_regimes()
    if missing:
        assert "not run in this build" in text
    for regime in regimes:
        assert f"### Regime {regime.key}:" in text
