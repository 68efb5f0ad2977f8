"""The installed recorder SIGKILLed mid-flight over real DDS, and modquad-inspect recovering it.

Numbered messages are published (header stamp = sequence number) until the recorder's own
metadata.yaml, kept current by its syncs, lists a few sync periods of them; publishing goes on
and the recorder is SIGKILLed between two messages. modquad-inspect must then read the crashed
bag without touching it, repair it with ``--recover``, and the repaired bag must hold exactly
the first messages published, every one published more than ``SURVIVAL_BOUND`` before the kill.
"""

import json
import os
import signal
import time

from process_helpers import ros_parameter_args
import pytest
import yaml

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
pytest.importorskip("rclpy")
rosbags_highlevel = pytest.importorskip("rosbags.highlevel")

from nav_msgs.msg import Odometry  # noqa: E402
from test_recorder import READY_TIMEOUT, run_inspect  # noqa: E402

from modquad_msgs.msg import ModuleStateArray  # noqa: E402
from modquad_sim.bag_recovery import mcap_is_closed  # noqa: E402
from modquad_sim.recorder import DEFAULT_SYNC_PERIOD  # noqa: E402

#: The issue's requirement: a SIGKILL costs at most about this much of the data, s.
SURVIVAL_BOUND = 1.0
PUBLISH_PERIOD = 0.005  # s (wall) between message pairs: 200 Hz per topic
SYNCS_BEFORE_KILL = 4  # sync periods of data the metadata must list before the kill
#: The flight topics' types, under a namespace of each run's own: the subscriptions of a killed
#: recorder linger in discovery until their lease ends and would count as matched readers.
TYPES = ("nav_msgs/msg/Odometry", "modquad_msgs/msg/ModuleStateArray")
#: Publisher and recorder history, messages: the whole run, so a recorder starved of CPU on a
#: busy machine still receives every message (reliable) and only the kill can lose any.
HISTORY_DEPTH = 10_000


def _listed_count(bag) -> int:
    """message_count of the recorder's current metadata.yaml (0 while it is unreadable)."""
    try:
        return int(
            yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
                "message_count"
            ]
        )
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return 0


def _numbered(k: int):
    odom = Odometry(child_frame_id="structure")
    odom.header.stamp.sec, odom.header.stamp.nanosec = 0, k
    state = ModuleStateArray(structure_id="crash", tilt=[0.0], twist=[0.0], thrust=[float(k)])
    state.header.stamp.sec, state.header.stamp.nanosec = 0, k
    return odom, state


@pytest.fixture
def crashed(start_executable, ros, tmp_path):
    """(bag, its topics, publish wall times ns by sequence number, kill wall time ns, metadata
    count at the kill).
    """
    bag = tmp_path / "crashed"
    run = f"/sigkill_{os.getpid()}_{time.monotonic_ns()}"
    topics = (f"{run}/ground_truth/odom", f"{run}/module_states")
    types = ",".join(f"{t}={m}" for t, m in zip(topics, TYPES, strict=True))
    recorder = start_executable(
        "modquad_sim",
        "recorder",
        *ros_parameter_args(
            output=bag,
            topics=f"[{','.join(topics)}]",
            types=f"[{types}]",
            queue_depth=HISTORY_DEPTH,
        ),
    )
    assert recorder.wait_for_output("recording", READY_TIMEOUT), recorder.output()
    odom_pub = ros.node.create_publisher(Odometry, topics[0], HISTORY_DEPTH)
    state_pub = ros.node.create_publisher(ModuleStateArray, topics[1], HISTORY_DEPTH)
    assert ros.spin_until(
        lambda: odom_pub.get_subscription_count() >= 1 and state_pub.get_subscription_count() >= 1,
        READY_TIMEOUT,
    )
    wanted = 2 * round(SYNCS_BEFORE_KILL * DEFAULT_SYNC_PERIOD / PUBLISH_PERIOD)
    published: list[int] = []
    deadline = time.monotonic() + 60.0
    listed = 0
    while listed < wanted:
        assert time.monotonic() < deadline, (
            f"the recorder's metadata.yaml listed only {listed} messages"
        )
        odom, state = _numbered(len(published))
        odom_pub.publish(odom)
        state_pub.publish(state)
        published.append(time.time_ns())
        ros.spin_for(PUBLISH_PERIOD)
        if len(published) % 10 == 0:
            listed = _listed_count(bag)
    # keep publishing for half a sync period more, so the kill falls between two syncs
    for _ in range(round(0.5 * DEFAULT_SYNC_PERIOD / PUBLISH_PERIOD)):
        odom, state = _numbered(len(published))
        odom_pub.publish(odom)
        state_pub.publish(state)
        published.append(time.time_ns())
        ros.spin_for(PUBLISH_PERIOD)
    killed_ns = time.time_ns()
    os.kill(recorder.pid, signal.SIGKILL)
    assert recorder.popen.wait(timeout=READY_TIMEOUT) == -signal.SIGKILL
    ros.node.destroy_publisher(odom_pub)
    ros.node.destroy_publisher(state_pub)
    return bag, topics, published, killed_ns, listed


def test_sigkilled_recorder_keeps_all_but_the_last_second(crashed):
    bag, topics, published, killed_ns, listed = crashed
    mcap = bag / "crashed.mcap"
    assert (bag / "metadata.yaml").is_file() and not mcap_is_closed(mcap)
    before = mcap.read_bytes()

    # read as it is: recovered into a temporary copy, the bag left untouched
    look = run_inspect(str(bag), "--json")
    assert look.returncode == 0, look.stderr
    seen = json.loads(look.stdout)["recovery"]
    assert seen["repaired_files"] == ["crashed.mcap"] and not seen["in_place"]
    assert mcap.read_bytes() == before

    result = run_inspect(str(bag), "--recover", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    recovery = report["recovery"]
    assert recovery["in_place"] and "recovered" in recovery["description"]
    assert recovery["listed_before"] >= listed  # the metadata was current up to the last sync
    assert mcap_is_closed(mcap)

    with rosbags_highlevel.AnyReader([bag]) as reader:
        received = {}
        assert {c.topic for c in reader.connections} == set(topics)
        for topic in topics:
            connections = [c for c in reader.connections if c.topic == topic]
            messages = [
                (t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=connections)
            ]
            received[topic] = messages
            numbers = [m.header.stamp.nanosec for _, m in messages]
            # exactly the first messages published, in order: nothing lost before the torn tail
            assert numbers == list(range(len(numbers))), topic
        counts = {topic: len(m) for topic, m in received.items()}
    assert {t["name"]: t["count"] for t in report["bag"]["topics"]} == counts
    assert recovery["messages"] == sum(counts.values()) >= listed

    survived_until = killed_ns - round(SURVIVAL_BOUND * 1e9)
    due = sum(1 for sent in published if sent <= survived_until)
    for topic, messages in received.items():
        assert len(messages) >= due, (
            f"{topic}: {len(messages)} recovered, {due} published > {SURVIVAL_BOUND} s before "
            "the kill"
        )
        last_received_ns = messages[-1][0]
        assert last_received_ns >= survived_until, (
            f"{topic}: the recovered data ends {(killed_ns - last_received_ns) * 1e-9:.3f} s "
            "before the kill"
        )
    assert all(len(m) <= len(published) for m in received.values())

    # a second --recover finds the MCAP intact and leaves it as it is (it only rebuilds the
    # metadata, as ros2 bag reindex does)
    repaired = mcap.read_bytes()
    again = run_inspect(str(bag), "--recover", "--json")
    assert again.returncode == 0, again.stderr
    second = json.loads(again.stdout)["recovery"]
    assert second["repaired_files"] == [] and second["metadata_rebuilt"]
    assert second["messages"] == recovery["messages"]
    assert mcap.read_bytes() == repaired
