"""Helpers shared by the DDS tests that are not fixtures (a conftest module cannot be imported
by name reliably: every package's test folder has one).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def find_executable(package: str, name: str) -> Path:
    """The installed ``lib/<package>/<name>`` on AMENT_PREFIX_PATH (where ``ros2 run`` looks);
    skips the test when the workspace is not built/sourced.
    """
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / package / name
        if prefix and candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    pytest.skip(
        f"{package}/{name} is not installed: "
        "run bash ros2_ws/bootstrap.sh and source ros2_ws/env.sh"
    )
