"""/odom as the simulator writes it and the controller reads it (needs the ROS messages)."""

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")
pytest.importorskip("nav_msgs.msg")

from modquad_common.body_state import make_state  # noqa: E402
from modquad_ctrl.conversions import MessageError, state_from_odometry  # noqa: E402
from modquad_sim.conversions import odometry_msg  # noqa: E402


def test_odometry_round_trip_through_the_simulator_conversion():
    q = np.array([math.cos(0.3), 0.2, -0.1, math.sin(0.3)])
    state = make_state((1.0, -2.0, 3.0), (0.4, -0.5, 0.6), q, (0.1, 0.2, -0.3))
    back = state_from_odometry(odometry_msg(state, 123, "world", "structure"))
    np.testing.assert_allclose(back, state, atol=1e-12)


def test_bad_odometry_raises():
    msg = odometry_msg(make_state(), 0, "world", "structure")
    msg.pose.pose.orientation.w = 0.0
    with pytest.raises(MessageError, match="zero quaternion"):
        state_from_odometry(msg)
    msg = odometry_msg(make_state(), 0, "world", "structure")
    msg.twist.twist.linear.y = float("inf")
    with pytest.raises(MessageError, match="NaN/inf"):
        state_from_odometry(msg)
