"""Throttled warnings: a node warns about bad input without flooding its log.

Pass ``throttle_duration_sec=WARN_PERIOD`` to the logger call itself: rclpy throttles per call
site (file and line), so a shared wrapper function would merge every warning into one.
"""

#: s between repeats of one throttled warning.
WARN_PERIOD = 2.0
