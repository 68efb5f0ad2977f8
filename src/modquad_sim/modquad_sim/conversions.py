"""Conversions between ROS messages and the simulator core (the only place that does them).

Quaternions: the core uses (w, x, y, z); geometry_msgs uses (x, y, z, w). Times: the core counts
sim time in integer nanoseconds; messages carry builtin_interfaces/Time (sec, nanosec).

The builders of the per-period messages take an optional ``out``: a message of the same type
(from an earlier call) that is refilled in place instead of built anew. rclpy serialises a
message inside ``publish()``, so the simulator node keeps one instance per topic and refills it
every control period (:class:`PeriodMessages`): no nested message objects are built per period,
and the array fields are handed over as ``array.array`` blocks filled from numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

from geometry_msgs.msg import Point, TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
import numpy.typing as npt
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from modquad_common.geometry import quaternion_to_rotation
from modquad_common.ros.messages import float64_array, set_stamp, time_msg, uint8_array
from modquad_common.stamps import stamp_ns
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray

from .errors import CommandError
from .sensors import NoiseParams

FloatArray = npt.NDArray[np.float64]


class CommandMismatchError(CommandError):
    """A ModuleCommandArray is for another structure (structure_id or array length)."""


def clock_msg(ns: int, out: Clock | None = None) -> Clock:
    """rosgraph_msgs/Clock at a sim time in ns (``out``: refilled in place)."""
    if out is None:
        return Clock(clock=time_msg(ns))
    set_stamp(out.clock, ns)
    return out


def command_from_msg(msg: ModuleCommandArray, structure_id: str, n: int) -> tuple[FloatArray, int]:
    """(command (n, 3) tilt rad, twist rad, thrust N; stamp ns) of a ModuleCommandArray.

    Raises :class:`CommandMismatchError` when it is for another structure_id or its arrays are
    not n long. NaN/inf entries are left for the core to reject.
    """
    if msg.structure_id != structure_id:
        raise CommandMismatchError(
            f"command for structure {msg.structure_id!r}, flying {structure_id!r}"
        )
    lengths = (len(msg.tilt), len(msg.twist), len(msg.thrust))
    if lengths != (n, n, n):
        raise CommandMismatchError(
            f"command arrays have lengths {lengths}, the structure has {n} modules"
        )
    command = np.column_stack(
        [np.asarray(msg.tilt, float), np.asarray(msg.twist, float), np.asarray(msg.thrust, float)]
    )
    return command, stamp_ns(msg.header.stamp)


def module_states_msg(
    actuators: FloatArray,
    available_max_thrusts: FloatArray,
    health: npt.ArrayLike,
    ns: int,
    structure_id: str,
    frame: str,
    out: ModuleStateArray | None = None,
) -> ModuleStateArray:
    """/module_states message at sim time ns: actuator states (n, 3) (tilt rad, twist rad,
    thrust N), available max thrusts (n,) N and health codes (n,) (modquad_common.health.Health).
    ``out``: a ModuleStateArray refilled in place.
    """
    msg = ModuleStateArray() if out is None else out
    msg.structure_id = structure_id
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    columns = np.asarray(actuators, dtype=np.float64).T  # rows: tilt, twist, thrust
    msg.tilt, msg.twist, msg.thrust = (float64_array(c) for c in columns)
    msg.available_max_thrust = float64_array(available_max_thrusts)
    msg.health = uint8_array(health)
    return msg


@lru_cache(maxsize=8)
def _covariances(noise: NoiseParams) -> tuple[FloatArray, FloatArray]:
    """(pose, twist) 6 x 6 row-major diagonal covariances of a noise setting."""
    pose_var = [noise.position_std**2] * 3 + [noise.attitude_std**2] * 3
    twist_var = [noise.velocity_std**2] * 3 + [noise.rate_std**2] * 3
    return np.diag(pose_var).ravel(), np.diag(twist_var).ravel()


def odometry_msg(
    state: FloatArray,
    ns: int,
    world_frame: str,
    structure_frame: str,
    noise: NoiseParams | None = None,
    out: Odometry | None = None,
) -> Odometry:
    """nav_msgs/Odometry of a body state (13,) (core layout, quaternion (w, x, y, z)).

    Pose in ``world_frame``; twist in ``structure_frame`` (= child_frame_id): the velocity is
    rotated into the structure frame. ``noise`` fills the diagonal covariances (None: zeros,
    the ground truth). ``out``: an Odometry refilled in place.
    """
    msg = Odometry() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = world_frame
    msg.child_frame_id = structure_frame
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = state.tolist()
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = px, py, pz
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = qx, qy, qz, qw
    v_body = quaternion_to_rotation(state[6:10]).T @ state[3:6]
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = v_body.tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = wx, wy, wz
    if noise is None:
        msg.pose.covariance[:] = 0.0
        msg.twist.covariance[:] = 0.0
    else:
        msg.pose.covariance[:], msg.twist.covariance[:] = _covariances(noise)
    return msg


def transform_msg(
    state: FloatArray, ns: int, world_frame: str, structure_frame: str
) -> TransformStamped:
    """TF transform world -> structure of a body state (13,) at sim time ns."""
    msg = TransformStamped()
    msg.header.stamp = time_msg(ns)
    msg.header.frame_id = world_frame
    msg.child_frame_id = structure_frame
    px, py, pz, _, _, _, qw, qx, qy, qz = state[:10].tolist()
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = px, py, pz
    r.x, r.y, r.z, r.w = qx, qy, qz, qw
    return msg


#: Arrow shaft diameter, head diameter, head length (m) of the thrust markers.
ARROW_SCALE = (0.02, 0.04, 0.05)


def _thrust_arrow(index: int, world_frame: str) -> Marker:
    marker = Marker(ns="thrust", id=index, type=Marker.ARROW, action=Marker.ADD)
    marker.header.frame_id = world_frame
    marker.points = [Point(), Point()]
    marker.scale.x, marker.scale.y, marker.scale.z = ARROW_SCALE
    marker.color.b, marker.color.a = 0.1, 1.0
    marker.pose.orientation.w = 1.0
    return marker


def thrust_markers_msg(
    state: FloatArray,
    positions: FloatArray,
    forces: FloatArray,
    max_thrusts: FloatArray,
    ns: int,
    world_frame: str,
    scale: float,
    out: MarkerArray | None = None,
) -> MarkerArray:
    """Arrows (namespace ``thrust``, one per module, id = module index) from each module centre
    along its force, ``scale`` m per N, in the world frame; colour from green (idle) to red (max
    thrust). ``out``: a MarkerArray of this function for as many modules, refilled in place
    (the arrows' frame is set when they are built).
    """
    rotation = quaternion_to_rotation(state[6:10])
    centres = state[0:3] + positions @ rotation.T
    tips = centres + scale * forces @ rotation.T
    fraction = np.clip(np.linalg.norm(forces, axis=1) / max_thrusts, 0.0, 1.0)
    n = len(positions)
    if out is None or len(out.markers) != n:
        out = MarkerArray(markers=[_thrust_arrow(i, world_frame) for i in range(n)])
    stamp = time_msg(ns)
    for marker, start, end, level in zip(
        out.markers, centres.tolist(), tips.tolist(), fraction.tolist(), strict=True
    ):
        marker.header.stamp = stamp
        tail, head = marker.points
        tail.x, tail.y, tail.z = start
        head.x, head.y, head.z = end
        marker.color.r, marker.color.g = level, 1.0 - level
    return out


def clear_markers_msg(world_frame: str) -> MarkerArray:
    """A MarkerArray that deletes every marker (sent when the structure changes)."""
    marker = Marker(ns="thrust", action=Marker.DELETEALL)
    marker.header.frame_id = world_frame
    return MarkerArray(markers=[marker])


@dataclass
class PeriodMessages:
    """The messages the simulator node publishes every control period, one instance per topic,
    refilled in place by the builders above (``markers`` is rebuilt when the module count
    changes).
    """

    clock: Clock = field(default_factory=Clock)
    odom: Odometry = field(default_factory=Odometry)
    truth: Odometry = field(default_factory=Odometry)
    states: ModuleStateArray = field(default_factory=ModuleStateArray)
    markers: MarkerArray | None = None
