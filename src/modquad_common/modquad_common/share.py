"""Where a package's installed data files are: ``share/<package>`` on AMENT_PREFIX_PATH (the
ament index of an installed workspace), else the package's source directory (a source tree run
without install). Pure: reads the environment only, no ament_index_python needed.
"""

from __future__ import annotations

import os
from pathlib import Path


def package_share_dir(package: str, source_dir: Path, subdir: str = "") -> Path:
    """``share/<package>/<subdir>`` of the first prefix of AMENT_PREFIX_PATH that has it, else
    ``source_dir / subdir`` (the source tree's copy).
    """
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / package / subdir
        if prefix and candidate.is_dir():
            return candidate
    return source_dir / subdir


__all__ = ["package_share_dir"]
