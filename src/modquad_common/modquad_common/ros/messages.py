"""Message builders used by more than one package (simulator, controller, tests).

Array fields are handed to the generated message classes as ``array.array`` filled from numpy
in one block copy: their setters take an ``array.array`` of the right type code as it is, while a
list is copied element by element (and checked element by element when ROS_PYTHON_CHECK_FIELDS
is set).
"""

from __future__ import annotations

import array

from builtin_interfaces.msg import Time
import numpy as np
import numpy.typing as npt

from modquad_common.stamps import NS_PER_S
from modquad_msgs.msg import ModuleCommandArray


def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time of a time in integer ns (>= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def set_stamp(stamp: Time, ns: int) -> Time:
    """Set a builtin_interfaces/Time in place to a time in integer ns (>= 0); returns it."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)
    return stamp


def float64_array(values: npt.ArrayLike) -> array.array:
    """``array.array('d')`` of the values (flattened in C order): a float64[] field's value."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def uint8_array(values: npt.ArrayLike) -> array.array:
    """``array.array('B')`` of the values (flattened in C order): a uint8[] field's value."""
    return array.array("B", np.ascontiguousarray(values, dtype=np.uint8).tobytes())


def module_command_array(
    command: npt.ArrayLike, structure_id: str, stamp: Time, frame: str
) -> ModuleCommandArray:
    """/module_commands of commands (n, 3) (tilt rad, twist rad, thrust N) answering ``stamp``."""
    columns = np.asarray(command, dtype=np.float64).T  # rows: tilt, twist, thrust
    msg = ModuleCommandArray(structure_id=structure_id)
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.tilt, msg.twist, msg.thrust = (float64_array(c) for c in columns)
    return msg
