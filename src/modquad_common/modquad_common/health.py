"""Module health codes: the one definition (simulator, controller, re-planner and messages).

The values are those of the ``health`` constants of ``modquad_msgs/msg/ModuleStateArray``
(``HEALTHY=0``, ``WEAK=1``, ``STUCK=2``, ``DEAD=3``); a test ties the two.
"""

from __future__ import annotations

from enum import IntEnum


class Health(IntEnum):
    """Health code of a module (the ``health`` constants of ModuleStateArray)."""

    HEALTHY = 0
    WEAK = 1
    STUCK = 2
    DEAD = 3


__all__ = ["Health"]
