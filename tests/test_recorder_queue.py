"""The recorder's subscription depth is what a reliable stream can run ahead of it, over DDS.

Fast DDS caps every reader's history at its resource limits (5,000 messages by default) whatever
the KEEP_LAST depth; the recorder lifts the cap (``modquad_sim.reader_limits``) before its
participant exists. A fresh process (the cap is read when the first participant is created)
subscribes with depth ``DEPTH``, does not take anything while ``DEPTH`` messages are published
and acknowledged (the middleware's threads receive them; nothing takes them), then takes what
its reader holds: every message with the cap lifted, fewer without. No timing is involved: the
publisher's own history holds the whole burst, so only the reader's history can drop messages.
"""

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros  # talks DDS
pytest.importorskip("rclpy")

from modquad_sim.reader_limits import FASTDDS_DEFAULT_MAX_SAMPLES  # noqa: E402
from modquad_sim.recorder import DEFAULT_QUEUE_DEPTH, QUEUE_DEPTH_RANGE  # noqa: E402

DEPTH = FASTDDS_DEFAULT_MAX_SAMPLES + 3000  # messages: beyond the middleware's own cap
TIMEOUT = 120.0  # s for the child process (start-up on a loaded machine, 8,000 messages)
ACK_WAIT = 60.0  # s at most for the lifted reader to acknowledge every message (an event)
#: s the capped run waits for acknowledgements that cannot come (the bound is never reached
#: when the cap is lifted, so it decides nothing)
CAPPED_ACK_WAIT = 5.0

CHILD = r"""
import json, sys, time
from modquad_sim.reader_limits import lift_reader_history_cap
from modquad_sim.recorder import QUEUE_DEPTH_RANGE
depth, lift, ack_wait = int(sys.argv[1]), sys.argv[2] == "lift", float(sys.argv[3])
profile = lift_reader_history_cap(QUEUE_DEPTH_RANGE[1]) if lift else None
import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
rclpy.init()
node = rclpy.create_node("queue_probe")
qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
topic = f"/recorder_queue_probe_{time.monotonic_ns()}"
subscription = node.create_subscription(Odometry, topic, lambda _: None, qos, raw=True)
publisher = node.create_publisher(Odometry, topic, qos)
deadline = time.monotonic() + 60.0
while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
message = Odometry()
for k in range(depth):
    message.header.stamp.nanosec = k
    publisher.publish(message)
acked = publisher.wait_for_all_acked(Duration(seconds=ack_wait))
held = 0
with subscription.handle:
    while subscription.handle.take_message(Odometry, True) is not None:
        held += 1
print(json.dumps({"acked": acked, "held": held, "lifted": profile is not None}))
node.destroy_node()
rclpy.shutdown()
if profile is not None:
    profile.unlink()
"""


def held_messages(ros_env, lift: bool, ack_wait: float) -> dict:
    env = {k: v for k, v in ros_env.items() if not k.startswith(("FASTRTPS_", "FASTDDS_"))}
    env.pop("SKIP_DEFAULT_XML", None)
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(DEPTH), "lift" if lift else "keep", str(ack_wait)],
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=os.path.dirname(__file__),
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_lifted_cap_makes_the_depth_the_bound(ros_env):
    lifted = held_messages(ros_env, lift=True, ack_wait=ACK_WAIT)
    assert lifted["lifted"] and lifted["acked"]
    assert lifted["held"] == DEPTH
    # without it the reader refuses what is beyond the middleware's cap (what the recorder had
    # before): the publisher never gets those acknowledged, whatever the wait
    capped = held_messages(ros_env, lift=False, ack_wait=CAPPED_ACK_WAIT)
    assert not capped["acked"]
    assert capped["held"] <= FASTDDS_DEFAULT_MAX_SAMPLES < DEPTH


def test_the_default_depth_is_within_the_lifted_cap():
    assert FASTDDS_DEFAULT_MAX_SAMPLES < DEFAULT_QUEUE_DEPTH <= QUEUE_DEPTH_RANGE[1]
