"""ament_flake8 over this package, as `colcon test` runs it on a Jazzy build farm.

Configured by the repository's ament_flake8.ini, which agrees with ruff (pyproject.toml): the
same line length, import order and quotes. (The file name carries the package name: pytest runs
every package's tests in one session.)
"""

from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1]
CONFIG = PACKAGE.parents[1] / "ament_flake8.ini"


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    main_with_errors = pytest.importorskip("ament_flake8.main").main_with_errors
    rc, errors = main_with_errors(argv=["--config", str(CONFIG), str(PACKAGE)])
    assert rc == 0, f"Found {len(errors)} code style errors / warnings:\n" + "\n".join(errors)
