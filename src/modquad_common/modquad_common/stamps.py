"""Integer-nanosecond time, the unit in which the cores count sim time (no rclpy).

The stamp helpers read any object with integer ``sec`` / ``nanosec`` fields: a
builtin_interfaces/Time or Duration from rclpy, or the same types decoded by ``rosbags``.

Stamps from the future: the simulator holds a command until ``command_timeout`` after its
stamp, so one command stamped ``sec = 2**31 - 1`` would be held forever, and the controller
echoes /odom stamps onto its commands. Both refuse a stamp more than a tolerance ahead of their
own notion of now (:func:`check_stamp_not_ahead`; sim time for the simulator, the node clock --
/clock under use_sim_time -- for the controller).
"""

from __future__ import annotations

from typing import Any

from .errors import ModquadError

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


def stamp_ns(stamp: Any) -> int:
    """Integer ns of a Time (``sec``, ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def duration_ns(duration: Any) -> int:
    """Integer ns of a Duration (``sec``, ``nanosec``; ``sec`` may be negative)."""
    return int(duration.sec) * NS_PER_S + int(duration.nanosec)


#: Default tolerance, s, of a stamp ahead of the receiver's time (the ``future_stamp_tolerance``
#: parameter of simulator_node and controller_node): a few control periods at 100 Hz.
DEFAULT_FUTURE_STAMP_TOLERANCE = 0.05
#: Accepted range of the tolerance parameter, s.
FUTURE_STAMP_TOLERANCE_RANGE = (0.0, 10.0)


class FutureStampError(ModquadError):
    """A message is stamped further in the future than the receiver tolerates."""


def check_stamp_not_ahead(stamp_ns: int, now_ns: int, tolerance_ns: int, now_name: str) -> None:
    """Raise :class:`FutureStampError` when ``stamp_ns`` is more than ``tolerance_ns`` after
    ``now_ns`` (integer ns; ``now_name`` says what ``now_ns`` is, e.g. "sim time").
    """
    lead = int(stamp_ns) - int(now_ns)
    if lead > tolerance_ns:
        raise FutureStampError(
            f"stamp {stamp_ns / NS_PER_S:.3f} s is {lead / NS_PER_S:.3f} s ahead of {now_name} "
            f"{now_ns / NS_PER_S:.3f} s (future_stamp_tolerance {tolerance_ns / NS_PER_S:g} s)"
        )
