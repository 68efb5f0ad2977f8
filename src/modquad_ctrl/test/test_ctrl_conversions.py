"""Message conversions of the controller node (need the ROS message packages); the /odom round
trip through the simulator's conversion is in modquad_bringup's test_bringup_odometry.py.
"""

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")
pytest.importorskip("trajectory_msgs.msg")

# after importorskip: flake8-import-order orders across statements, ruff (the contract) does not
from builtin_interfaces.msg import Time  # noqa: E402, I100

from modquad_ctrl.conversions import (  # noqa: E402
    MessageError,
    reference_from_msg,
    reference_msg,
)
from modquad_ctrl.trajectories import SixDof  # noqa: E402


def test_reference_round_trip():
    ref = SixDof().sample(2.7)
    msg = reference_msg(ref, Time(sec=2, nanosec=700_000_000), "world")
    # due at header.stamp + time_from_start: the stamp of the state it answers
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 700_000_000)
    assert (msg.points[0].time_from_start.sec, msg.points[0].time_from_start.nanosec) == (0, 0)
    back = reference_from_msg(msg)
    for name in (
        "position",
        "velocity",
        "acceleration",
        "quaternion",
        "angular_velocity",
        "angular_acceleration",
    ):
        np.testing.assert_allclose(
            getattr(back, name), getattr(ref, name), atol=1e-12, err_msg=name
        )


def test_empty_reference_raises():
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    with pytest.raises(MessageError, match="one point"):
        reference_from_msg(MultiDOFJointTrajectory())
