"""Conversions between ROS messages and the controller core (the only place that does them).

* /odom (nav_msgs/Odometry): pose in the world frame, twist in the structure frame (child
  frame, as the simulator publishes it) -> body state (13,) of :mod:`modquad_common.body_state`
  (velocity rotated into the world frame, quaternion (w, x, y, z)).
* /reference (trajectory_msgs/MultiDOFJointTrajectory, one point, joint ``structure``): the
  transform is the pose in the world frame; velocities[0].linear and accelerations[0].linear are
  world-frame m/s and m/s^2; velocities[0].angular and accelerations[0].angular are the
  reference's angular velocity (rad/s) and acceleration (rad/s^2) in the *reference* structure
  frame (what :class:`modquad_ctrl.trajectories.Reference` holds). A point without velocities or
  accelerations means zeros.
* /module_commands, /wrench_cmd from the core's arrays.
* /diagnostics (diagnostic_msgs/DiagnosticArray) from a :class:`.supervision.FlightReport`.

Quaternions: (w, x, y, z) in the core, (x, y, z, w) in geometry_msgs.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import numpy.typing as npt
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from modquad_common.errors import ModquadError
from modquad_common.geometry import quaternion_to_rotation

from .supervision import DIAGNOSTIC_NAME, FlightReport
from .trajectories import Reference

FloatArray = npt.NDArray[np.float64]
#: Joint name of the one "joint" of a /reference message.
REFERENCE_JOINT = "structure"


class MessageError(ModquadError):
    """A message cannot be used (non-finite numbers, zero quaternion, missing point)."""


def _finite(values: list[float], what: str) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise MessageError(f"{what} has NaN/inf entries")
    return array


def _quaternion(q, what: str) -> FloatArray:
    array = _finite([q.w, q.x, q.y, q.z], what)
    norm = float(np.linalg.norm(array))
    if norm < 1e-6:
        raise MessageError(f"{what} is a zero quaternion")
    return array / norm


#: The /odom groups of :func:`state_from_odometry`'s 13 values, in the order they are checked.
_ODOM_GROUPS = (
    ("odometry position", slice(0, 3)),
    ("odometry orientation", slice(3, 7)),
    ("odometry linear velocity", slice(7, 10)),
    ("odometry angular velocity", slice(10, 13)),
)


def state_from_odometry(msg: Odometry) -> FloatArray:
    """Body state (13,) of an /odom message (pose world, twist structure frame).

    Raises :class:`MessageError` naming the first group (position, orientation, linear
    velocity, angular velocity) with NaN/inf entries, or a zero orientation quaternion.
    """
    pose, twist = msg.pose.pose, msg.twist.twist
    p, q, v, w = pose.position, pose.orientation, twist.linear, twist.angular
    # one array of the message's numbers (w first), checked at once
    values = np.array(
        [p.x, p.y, p.z, q.w, q.x, q.y, q.z, v.x, v.y, v.z, w.x, w.y, w.z], dtype=np.float64
    )
    finite = np.isfinite(values)
    bad = [name for name, part in _ODOM_GROUPS if not finite[part].all()]
    if bad and bad[0] in ("odometry position", "odometry orientation"):
        raise MessageError(f"{bad[0]} has NaN/inf entries")
    norm = float(np.linalg.norm(values[3:7]))
    if norm < 1e-6:
        raise MessageError("odometry orientation is a zero quaternion")
    if bad:
        raise MessageError(f"{bad[0]} has NaN/inf entries")
    quaternion = values[3:7] / norm
    state = np.empty(13)
    state[0:3] = values[0:3]
    state[3:6] = quaternion_to_rotation(quaternion) @ values[7:10]
    state[6:10] = quaternion
    state[10:13] = values[10:13]
    return state


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def reference_from_msg(msg: MultiDOFJointTrajectory) -> Reference:
    """The setpoint of a /reference message (its first point; see the module docstring)."""
    if not msg.points or not msg.points[0].transforms:
        raise MessageError("a /reference message needs one point with one transform")
    point = msg.points[0]
    transform = point.transforms[0]
    position = _finite(_xyz(transform.translation), "reference translation")
    quaternion = _quaternion(transform.rotation, "reference rotation")
    velocity, angular_velocity = np.zeros(3), np.zeros(3)
    acceleration, angular_acceleration = np.zeros(3), np.zeros(3)
    if point.velocities:
        velocity = _finite(_xyz(point.velocities[0].linear), "reference velocity")
        angular_velocity = _finite(_xyz(point.velocities[0].angular), "reference angular velocity")
    if point.accelerations:
        acceleration = _finite(_xyz(point.accelerations[0].linear), "reference acceleration")
        angular_acceleration = _finite(
            _xyz(point.accelerations[0].angular), "reference angular acceleration"
        )
    return Reference(
        position, velocity, acceleration, quaternion, angular_velocity, angular_acceleration
    )


def _twist(linear: FloatArray, angular: FloatArray) -> Twist:
    twist = Twist()
    twist.linear.x, twist.linear.y, twist.linear.z = np.asarray(linear, dtype=np.float64).tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = np.asarray(
        angular, dtype=np.float64
    ).tolist()
    return twist


def reference_msg(reference: Reference, stamp: Time, frame: str) -> MultiDOFJointTrajectory:
    """A /reference message of the setpoint for time ``stamp``: one point with time_from_start 0
    (a trajectory message's point is due at header.stamp + time_from_start, which is how the bag
    inspector aligns it with the state).
    """
    msg = MultiDOFJointTrajectory(joint_names=[REFERENCE_JOINT])
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = np.asarray(
        reference.position, dtype=np.float64
    ).tolist()
    w, x, y, z = np.asarray(reference.quaternion, dtype=np.float64).tolist()
    transform.rotation.x, transform.rotation.y, transform.rotation.z, transform.rotation.w = (
        x,
        y,
        z,
        w,
    )
    point = MultiDOFJointTrajectoryPoint(
        transforms=[transform],
        velocities=[_twist(reference.velocity, reference.angular_velocity)],
        accelerations=[_twist(reference.acceleration, reference.angular_acceleration)],
        time_from_start=Duration(sec=0, nanosec=0),
    )
    msg.points = [point]
    return msg


def wrench_msg(wrench: FloatArray, stamp: Time, frame: str) -> WrenchStamped:
    """/wrench_cmd of a wrench (6,) [force N; torque N m] in the structure frame."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    f, tau = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, tau.x, tau.y, tau.z = np.asarray(wrench, dtype=np.float64).tolist()
    return msg


def diagnostics_msg(report: FlightReport, stamp: Time) -> DiagnosticArray:
    """/diagnostics: one DiagnosticStatus :data:`.supervision.DIAGNOSTIC_NAME` (hardware_id the
    structure_id, message the status line, the report's key-values).
    """
    status = DiagnosticStatus(
        level=bytes([report.level]),
        name=DIAGNOSTIC_NAME,
        message=report.status_text,
        hardware_id=report.structure_id,
        values=[KeyValue(key=key, value=value) for key, value in report.values()],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


__all__ = [
    "MessageError",
    "diagnostics_msg",
    "REFERENCE_JOINT",
    "reference_from_msg",
    "reference_msg",
    "state_from_odometry",
    "wrench_msg",
]
