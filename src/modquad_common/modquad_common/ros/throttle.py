"""Throttled warnings: a node warns about bad input without flooding its log.

Pass ``throttle_duration_sec=WARN_PERIOD`` to the logger call itself: rclpy throttles per call
site (file and line), so a shared wrapper function would merge every warning into one. Where one
call site reports several distinct things (two different bad structures, errors of different
callbacks), :class:`KeyedThrottle` throttles per key instead.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
import time

#: s between repeats of one throttled warning.
WARN_PERIOD = 2.0
#: Keys a :class:`KeyedThrottle` remembers (least recently logged forgotten first): bounded
#: memory under a flood of distinct keys.
THROTTLE_KEYS = 256


class KeyedThrottle:
    """At most one log line per key per ``period`` s (monotonic clock); counts what it held back.

    Parameters
    ----------
    log : callable taking the text to log.
    period : s between two lines of one key.
    keys : keys remembered at most.
    clock : s, monotonic (injectable for tests).
    """

    def __init__(
        self,
        log: Callable[[str], object],
        period: float = WARN_PERIOD,
        keys: int = THROTTLE_KEYS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log, self._period, self._keys, self._clock = log, period, keys, clock
        self._last: OrderedDict[str, tuple[float, int]] = OrderedDict()  # key -> (time, held back)

    def __call__(self, key: str, text: str) -> bool:
        """Log ``text`` unless ``key`` was logged less than ``period`` ago; True when logged."""
        now = self._clock()
        last, held = self._last.get(key, (None, 0))
        if last is not None and now - last < self._period:
            self._last[key] = (last, held + 1)
            return False
        self._log(text + (f" ({held} more like it since the last report)" if held else ""))
        self._last[key] = (now, 0)
        self._last.move_to_end(key)
        while len(self._last) > self._keys:
            self._last.popitem(last=False)
        return True
