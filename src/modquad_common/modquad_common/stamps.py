"""Integer-nanosecond time, the unit in which the cores count sim time (no rclpy).

The stamp helpers read any object with integer ``sec`` / ``nanosec`` fields: a
builtin_interfaces/Time or Duration from rclpy, or the same types decoded by ``rosbags``.
"""

from __future__ import annotations

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


def stamp_ns(stamp) -> int:
    """Integer ns of a Time (``sec``, ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def duration_ns(duration) -> int:
    """Integer ns of a Duration (``sec``, ``nanosec``; ``sec`` may be negative)."""
    return int(duration.sec) * NS_PER_S + int(duration.nanosec)
