"""Conversions between ROS messages and the simulator core (the only place that does them).

Quaternions: the core uses (w, x, y, z); geometry_msgs uses (x, y, z, w). Times: the core counts
sim time in integer nanoseconds; messages carry builtin_interfaces/Time (sec, nanosec).
"""

from __future__ import annotations

from geometry_msgs.msg import Point, TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
import numpy.typing as npt
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from modquad_common.geometry import quaternion_to_rotation
from modquad_common.ros.messages import time_msg
from modquad_common.stamps import stamp_ns
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray

from .errors import CommandError
from .sensors import NoiseParams

FloatArray = npt.NDArray[np.float64]


class CommandMismatchError(CommandError):
    """A ModuleCommandArray is for another structure (structure_id or array length)."""


def clock_msg(ns: int) -> Clock:
    """rosgraph_msgs/Clock at a sim time in ns."""
    return Clock(clock=time_msg(ns))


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
) -> ModuleStateArray:
    """/module_states message at sim time ns: actuator states (n, 3) (tilt rad, twist rad,
    thrust N), available max thrusts (n,) N and health codes (n,) (modquad_common.health.Health).
    """
    msg = ModuleStateArray(structure_id=structure_id)
    msg.header.stamp = time_msg(ns)
    msg.header.frame_id = frame
    msg.tilt = actuators[:, 0].tolist()
    msg.twist = actuators[:, 1].tolist()
    msg.thrust = actuators[:, 2].tolist()
    msg.available_max_thrust = np.asarray(available_max_thrusts, dtype=np.float64).tolist()
    msg.health = np.asarray(health, dtype=np.uint8).tolist()
    return msg


def odometry_msg(
    state: FloatArray,
    ns: int,
    world_frame: str,
    structure_frame: str,
    noise: NoiseParams | None = None,
) -> Odometry:
    """nav_msgs/Odometry of a body state (13,) (core layout, quaternion (w, x, y, z)).

    Pose in ``world_frame``; twist in ``structure_frame`` (= child_frame_id): the velocity is
    rotated into the structure frame. ``noise`` fills the diagonal covariances (None: zeros,
    the ground truth).
    """
    msg = Odometry()
    msg.header.stamp = time_msg(ns)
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
    if noise is not None:
        pose_var = [noise.position_std**2] * 3 + [noise.attitude_std**2] * 3
        twist_var = [noise.velocity_std**2] * 3 + [noise.rate_std**2] * 3
        msg.pose.covariance = np.diag(pose_var).ravel()
        msg.twist.covariance = np.diag(twist_var).ravel()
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


def thrust_markers_msg(
    state: FloatArray,
    positions: FloatArray,
    forces: FloatArray,
    max_thrusts: FloatArray,
    ns: int,
    world_frame: str,
    scale: float,
) -> MarkerArray:
    """Arrows (namespace ``thrust``, one per module, id = module index) from each module centre
    along its force, ``scale`` m per N, in the world frame; colour from green (idle) to red (max
    thrust).
    """
    rotation = quaternion_to_rotation(state[6:10])
    centres = state[0:3] + positions @ rotation.T
    tips = centres + scale * forces @ rotation.T
    fraction = np.clip(np.linalg.norm(forces, axis=1) / max_thrusts, 0.0, 1.0)
    stamp = time_msg(ns)
    array = MarkerArray()
    for i, (start, end, level) in enumerate(
        zip(centres.tolist(), tips.tolist(), fraction.tolist(), strict=True)
    ):
        marker = Marker(ns="thrust", id=i, type=Marker.ARROW, action=Marker.ADD)
        marker.header.stamp = stamp
        marker.header.frame_id = world_frame
        marker.points = [
            Point(x=start[0], y=start[1], z=start[2]),
            Point(x=end[0], y=end[1], z=end[2]),
        ]
        marker.scale.x, marker.scale.y, marker.scale.z = (
            0.02,
            0.04,
            0.05,
        )  # shaft, head diameter, head length
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = (
            level,
            1.0 - level,
            0.1,
            1.0,
        )
        marker.pose.orientation.w = 1.0
        array.markers.append(marker)
    return array


def clear_markers_msg(world_frame: str) -> MarkerArray:
    """A MarkerArray that deletes every marker (sent when the structure changes)."""
    marker = Marker(ns="thrust", action=Marker.DELETEALL)
    marker.header.frame_id = world_frame
    return MarkerArray(markers=[marker])
