"""Message builders used by more than one package (simulator, controller, tests)."""

from __future__ import annotations

from builtin_interfaces.msg import Time
import numpy as np
import numpy.typing as npt

from modquad_common.stamps import NS_PER_S
from modquad_msgs.msg import ModuleCommandArray


def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time of a time in integer ns (>= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def module_command_array(
    command: npt.ArrayLike, structure_id: str, stamp: Time, frame: str
) -> ModuleCommandArray:
    """/module_commands of commands (n, 3) (tilt rad, twist rad, thrust N) answering ``stamp``."""
    values = np.asarray(command, dtype=np.float64)
    msg = ModuleCommandArray(structure_id=structure_id)
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.tilt = values[:, 0].tolist()
    msg.twist = values[:, 1].tolist()
    msg.thrust = values[:, 2].tolist()
    return msg
