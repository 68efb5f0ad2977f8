"""ament_pep257 over this package, as `colcon test` runs it on a Jazzy build farm.

The pep257 convention (what ruff checks, pyproject.toml) less the docstring codes that
ament_flake8.ini ignores: one list for flake8-docstrings and ament_pep257. (ament_pep257's own
"ament" convention enables every code outside its ignore list, D213 and D413 among them, which
contradict ruff's.)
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
    codes = ignored_docstring_codes()
    rc = main(argv=[str(PACKAGE), "--convention", "pep257", "--add-ignore", *codes])
    assert rc == 0, "Found code style errors / warnings"
