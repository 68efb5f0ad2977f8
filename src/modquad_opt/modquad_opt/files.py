"""Reading the text files users hand us (inventories, structure files) with named errors."""

from __future__ import annotations

from pathlib import Path

from .errors import ModquadError


def read_text(path: Path, error: type[ModquadError]) -> str:
    """The UTF-8 text of ``path``; an unreadable or non-text file raises ``error`` with the reason."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as failure:
        raise error(f"cannot read {path}: {failure.strerror or failure}") from None
    except UnicodeDecodeError:
        raise error(f"{path} is not a UTF-8 text file") from None
