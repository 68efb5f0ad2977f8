"""argparse types shared by the modquad CLIs (modquad-plan, modquad-inspect, modquad-fly)."""

from __future__ import annotations

import argparse
import math

#: Characters of an argument quoted in an argparse error (a longer one is cut).
QUOTED_ARGUMENT_CHARS = 60


def _quoted(text: str) -> str:
    cut = text if len(text) <= QUOTED_ARGUMENT_CHARS else text[:QUOTED_ARGUMENT_CHARS] + "..."
    return repr(cut)


def finite_float(text: str) -> float:
    """Argparse type: a finite float (the error quotes at most QUOTED_ARGUMENT_CHARS of it)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {_quoted(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {_quoted(text)}")
    return value
