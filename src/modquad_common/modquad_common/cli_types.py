"""argparse pieces shared by the modquad CLIs (modquad-plan, modquad-replan-fault, modquad-inspect,
modquad-fly): option types that refuse NaN/inf and out-of-range values, and a parser whose usage
errors quote a bounded part of what they were given.

Every type raises ``argparse.ArgumentTypeError`` with at most :data:`QUOTED_ARGUMENT_CHARS`
characters of the argument (a 5000-digit seed costs nothing: its length is checked before
``int`` parses it, so ``sys.set_int_max_str_digits`` never shows).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import re
from typing import NoReturn

#: Characters of an argument quoted in an argparse error (a longer one is cut).
QUOTED_ARGUMENT_CHARS = 60
#: Longest integer argument, characters (sign included): more than any int64.
MAX_INTEGER_CHARS = 20
#: Seeds are integers in [0, SEED_LIMIT) (they travel in int64 message fields).
SEED_LIMIT = 2**63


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


def float_in(low: float, high: float, *, low_open: bool = False, unit: str = "") -> Callable:
    """Argparse type: a finite float in [low, high] (``low_open``: in (low, high])."""
    suffix = f" {unit}" if unit else ""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}]{suffix}"

    def parse(text: str) -> float:
        value = finite_float(text)
        if not (low < value <= high if low_open else low <= value <= high):
            raise argparse.ArgumentTypeError(f"must be in {interval}, got {_quoted(text)}")
        return value

    parse.__name__ = f"float in {interval}"
    return parse


def int_in(low: int, high: int) -> Callable:
    """Argparse type: an integer in [low, high] (its length is checked before it is parsed)."""

    def parse(text: str) -> int:
        try:
            value = int(text) if len(text.strip()) <= MAX_INTEGER_CHARS else None
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {_quoted(text)}") from None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be an integer in [{low}, {high}], got {_quoted(text)}"
            )
        return value

    parse.__name__ = f"integer in [{low}, {high}]"
    return parse


def seed_int(text: str) -> int:
    """Argparse type: a seed, an integer in [0, 2^63)."""
    try:
        value = int(text) if len(text.strip()) <= MAX_INTEGER_CHARS else -1
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {_quoted(text)}") from None
    if not 0 <= value < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2^63), got {_quoted(text)}")
    return value


_LONG_QUOTED = re.compile(rf"'([^']{{{QUOTED_ARGUMENT_CHARS}}})[^']+'")


class BoundedArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose error messages quote at most QUOTED_ARGUMENT_CHARS characters of
    any value (argparse's own "invalid choice: '<the whole argument>'" included).
    """

    def error(self, message: str) -> NoReturn:
        super().error(_LONG_QUOTED.sub(r"'\1...'", message))
