"""The physics/control rate rule shared by the simulator node and the ROS-free runner."""

from __future__ import annotations

from .stamps import NS_PER_S


def physics_substeps(control_rate: float, physics_rate: float) -> int | None:
    """Physics steps per control period, or None when the rates do not fit together.

    They fit when ``physics_rate`` (Hz) is an integer multiple of ``control_rate`` (Hz) whose
    steps divide the control period (``round(1e9 / control_rate)`` ns) in whole nanoseconds.
    The caller raises its own named error with the rates on None.
    """
    substeps = round(physics_rate / control_rate)
    period_ns = round(NS_PER_S / control_rate)
    if (
        substeps < 1
        or abs(substeps * control_rate - physics_rate) > 1e-9 * physics_rate
        or period_ns % substeps
    ):
        return None
    return substeps
