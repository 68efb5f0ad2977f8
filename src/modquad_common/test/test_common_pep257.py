"""ament_pep257 over this package, as `colcon test` runs it on a Jazzy build farm.

Its "ament" convention plus the docstring codes that ament_flake8.ini ignores (one list for
both, agreeing with ruff's pydocstyle rules in pyproject.toml).
"""

import configparser
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1]
CONFIG = PACKAGE.parents[1] / "ament_flake8.ini"


def ignored_docstring_codes() -> list[str]:
    parser = configparser.ConfigParser()
    parser.read(CONFIG)
    codes = parser["flake8"]["extend-ignore"].replace("\n", ",").split(",")
    return sorted(c.strip() for c in codes if c.strip().startswith("D"))


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    main = pytest.importorskip("ament_pep257.main").main
    rc = main(argv=[str(PACKAGE), "--add-ignore", *ignored_docstring_codes()])
    assert rc == 0, "Found code style errors / warnings"
