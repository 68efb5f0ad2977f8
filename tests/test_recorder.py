"""The installed recorder over real DDS, and modquad-inspect on what it wrote.

Known messages are published with rclpy, the recorder is stopped with SIGINT (and SIGTERM), and
the bag is read back with rosbags: metadata.yaml present, counts equal and the recorded CDR bytes
decoding to exactly the published messages, then modquad-inspect's metrics against the published
closed forms.
"""

import json
import math
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
pytest.importorskip("rclpy")
rosbags_highlevel = pytest.importorskip("rosbags.highlevel")

from geometry_msgs.msg import Point, Transform, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402

from modquad_msgs.msg import FlightStructure, Module, ModuleStateArray  # noqa: E402

SAMPLES = 40
PERIOD_NS = 10_000_000  # 100 Hz stamps
OFFSET = (0.03, -0.04, 0.0)  # m, truth - reference: |offset| = 0.05 m
YAW_ERROR = 0.1  # rad, truth yaw - reference yaw
MAX_THRUST = (10.0, 12.0, 15.0)  # N
READY_TIMEOUT = 60.0  # s: node start-up on a loaded 2-core machine took up to ~20 s


def inspect_command() -> list[str]:
    exe = shutil.which("modquad-inspect")
    return [exe] if exe else [sys.executable, "-m", "modquad_sim.inspect_cli"]


def run_inspect(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*inspect_command(), *args], capture_output=True, text=True, timeout=60)


def yaw_quaternion(msg, yaw: float) -> None:
    msg.x, msg.y, msg.z, msg.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def stamp(msg, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def thrusts(k: int) -> list[float]:
    # sample k: (2 + k/10, 5, 8 + k/5) N; module 3 reaches its 15 N limit from k = 35 on
    return [2.0 + 0.1 * k, 5.0, min(8.0 + 0.2 * k, 15.0)]


def all_acknowledged(publishers) -> bool:
    """Wait until the recorder's reliable readers hold every message published (it writes what
    it holds before it closes the bag on a stop signal); False after READY_TIMEOUT s.
    """
    from rclpy.duration import Duration

    return all(p.wait_for_all_acked(Duration(seconds=READY_TIMEOUT)) for p in publishers)


def make_messages():
    structure = FlightStructure(
        structure_id="rec-test",
        module_size=0.4,
        fitness=-12.5,
        over_actuated=True,
        method="ga1",
        seed=7,
    )
    structure.modules = [
        Module(id=f"m{i}", mass=1.5, max_thrust=t) for i, t in enumerate(MAX_THRUST)
    ]
    structure.aim = [2, 0, 0, 0, 3, 0, 1, 0, 0, 0, 0, 2]
    structure.positions = [Point(x=-0.4), Point(), Point(y=0.4)]
    truth, reference, states = [], [], []
    for k in range(SAMPLES):
        ns = 1_000_000_000 + k * PERIOD_NS
        setpoint = (0.01 * k, 0.5, 1.0 + 0.02 * k)
        yaw = 0.3 + 0.01 * k
        odom = Odometry(child_frame_id="structure")
        odom.header.frame_id = "world"
        stamp(odom, ns)
        p = odom.pose.pose.position
        p.x, p.y, p.z = (s + o for s, o in zip(setpoint, OFFSET, strict=True))
        yaw_quaternion(odom.pose.pose.orientation, yaw + YAW_ERROR)
        truth.append(odom)
        ref = MultiDOFJointTrajectory(joint_names=["structure"])
        ref.header.frame_id = "world"
        stamp(ref, ns)
        transform = Transform()
        transform.translation.x, transform.translation.y, transform.translation.z = setpoint
        yaw_quaternion(transform.rotation, yaw)
        ref.points = [
            MultiDOFJointTrajectoryPoint(
                transforms=[transform], velocities=[Twist()], accelerations=[Twist()]
            )
        ]
        reference.append(ref)
        state = ModuleStateArray(
            structure_id="rec-test", tilt=[0.0] * 3, twist=[0.0] * 3, thrust=thrusts(k)
        )
        state.available_max_thrust, state.health = [30.0] * 3, [0] * 3
        stamp(state, ns)
        states.append(state)
    return structure, truth, reference, states


@pytest.fixture(scope="module")
def recorded(start_executable_module, ros, tmp_path_factory):
    """Publish the known messages through a running recorder.

    Returns (bag path, messages, output).
    """
    structure, truth, reference, states = make_messages()
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    structure_pub = ros.node.create_publisher(FlightStructure, "/flight_structure", latched)
    structure_pub.publish(structure)  # before the recorder exists: only transient local gets it
    pubs = {
        "/ground_truth/odom": ros.node.create_publisher(Odometry, "/ground_truth/odom", 100),
        "/reference": ros.node.create_publisher(MultiDOFJointTrajectory, "/reference", 100),
        "/module_states": ros.node.create_publisher(ModuleStateArray, "/module_states", 100),
    }
    bag = tmp_path_factory.mktemp("bags") / "flight"
    recorder = start_executable_module(
        "modquad_sim", "recorder", "--ros-args", "-p", f"output:={bag}"
    )
    assert recorder.wait_for_output("recording", READY_TIMEOUT), recorder.output()
    all_pubs = [structure_pub, *pubs.values()]
    assert ros.spin_until(
        lambda: all(p.get_subscription_count() >= 1 for p in all_pubs), READY_TIMEOUT
    ), recorder.output()
    for odom, ref, state in zip(truth, reference, states, strict=True):
        pubs["/ground_truth/odom"].publish(odom)
        pubs["/reference"].publish(ref)
        pubs["/module_states"].publish(state)
    assert all_acknowledged(all_pubs), recorder.output()
    code = recorder.stop()
    for publisher in all_pubs:
        ros.node.destroy_publisher(publisher)
    messages = {
        "/flight_structure": [structure],
        "/ground_truth/odom": truth,
        "/reference": reference,
        "/module_states": states,
    }
    return bag, messages, code, recorder.output()


def test_recorder_exits_cleanly_on_sigint(recorded):
    bag, _, code, output = recorded
    assert code == 0, output
    assert "Traceback" not in output
    assert "bag closed" in output
    assert (bag / "metadata.yaml").is_file()
    assert (bag / "flight.mcap").is_file()


def test_bag_holds_exactly_the_published_messages(recorded):
    bag, messages, _, _ = recorded
    with rosbags_highlevel.AnyReader([bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {
            "/flight_structure": "modquad_msgs/msg/FlightStructure",
            "/ground_truth/odom": "nav_msgs/msg/Odometry",
            "/reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
            "/module_states": "modquad_msgs/msg/ModuleStateArray",
        }
        for topic, published in messages.items():
            connections = [c for c in reader.connections if c.topic == topic]
            raw = [data for _, _, data in reader.messages(connections=connections)]
            assert len(raw) == len(published), topic
            # rclpy's own serialisation leaves CDR padding bytes uninitialised, so compare the
            # recorded bytes decoded by rclpy (exactly the bytes received) with what was sent
            assert [deserialize_message(bytes(r), type(published[0])) for r in raw] == published, (
                topic
            )
        # decoded through the definitions embedded in the bag (no rclpy involved)
        (connection,) = [c for c in reader.connections if c.topic == "/flight_structure"]
        ((_, _, raw),) = reader.messages(connections=[connection])
        decoded = reader.deserialize(raw, connection.msgtype)
        assert decoded.structure_id == "rec-test" and [
            m.max_thrust for m in decoded.modules
        ] == list(MAX_THRUST)
        assert connection.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    metadata = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in metadata and "message_count: 121" in metadata


def test_inspect_reports_the_published_metrics(recorded, tmp_path):
    bag, _, _, _ = recorded
    plot = tmp_path / "flight.png"
    result = run_inspect(str(bag), "--json", "--plot", str(plot))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    counts = {t["name"]: t["count"] for t in report["bag"]["topics"]}
    assert counts == {
        "/flight_structure": 1,
        "/ground_truth/odom": SAMPLES,
        "/reference": SAMPLES,
        "/module_states": SAMPLES,
    }
    # the stamp rate is the rate of the header stamps (100 Hz here), whatever the publishing pace
    topics = {t["name"]: t for t in report["bag"]["topics"]}
    for name in ("/ground_truth/odom", "/reference", "/module_states"):
        assert topics[name]["stamped"], name
        assert topics[name]["stamp_rate"] == pytest.approx(1e9 / PERIOD_NS, rel=1e-12), name
        span = (SAMPLES - 1) * PERIOD_NS * 1e-9
        assert topics[name]["stamp_duration"] == pytest.approx(span), name
        assert topics[name]["receive_rate"] > 0.0
    assert topics["/flight_structure"]["stamp_rate"] == 0.0  # one message: no rate
    (structure,) = report["structures"]
    assert (structure["structure_id"], structure["n"], structure["fitness"]) == (
        "rec-test",
        3,
        -12.5,
    )
    tracking = report["tracking"]
    assert tracking["position_rms"] == pytest.approx(math.hypot(*OFFSET), rel=1e-9)
    assert tracking["attitude_rms"] == pytest.approx(YAW_ERROR, rel=1e-9)
    assert tracking["unmatched"] == 0 and tracking["time"]["samples"] == SAMPLES
    assert tracking["time"]["sample_rate"] == pytest.approx(1e9 / PERIOD_NS)
    (thrust,) = report["thrust"]
    table = np.array([thrusts(k) for k in range(SAMPLES)])
    assert thrust["energy_index"] == pytest.approx(float(np.sum(table**2)), rel=1e-12)
    assert thrust["max_fraction"] == pytest.approx(1.0)  # module 3 at 15 of 15 N
    assert thrust["saturated_samples"] == SAMPLES - 35
    assert plot.is_file() and plot.stat().st_size > 1000
    text = run_inspect(str(bag))
    assert (
        text.returncode == 0 and "position RMS error" in text.stdout and "rec-test" in text.stdout
    )
    assert "stamp Hz" in text.stdout and "receive Hz" in text.stdout
    assert "(header stamps)" in text.stdout
    listing = run_inspect(str(bag), "--topic-list")
    assert (
        listing.returncode == 0
        and "/module_states" in listing.stdout
        and "RMS" not in listing.stdout
    )


def test_inspect_without_reference_reports_state_only(recorded, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    from modquad_sim.bag_io import MessageTypes

    _, messages, _, _ = recorded
    bag = tmp_path / "no_reference"
    types = MessageTypes()
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        msgdef, digest = types.definition("nav_msgs/msg/Odometry")
        connection = writer.add_connection(
            "/ground_truth/odom", "nav_msgs/msg/Odometry", msgdef=msgdef, rihs01=digest
        )
        for k, odom in enumerate(messages["/ground_truth/odom"]):
            writer.write(connection, k * PERIOD_NS, serialize_message(odom))
    result = run_inspect(str(bag), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["tracking"] is None
    assert any("no /reference" in note for note in report["notes"])
    x = [0.01 * k + OFFSET[0] for k in range(SAMPLES)]
    assert report["state_statistics"]["position_max"][0] == pytest.approx(max(x))
    assert report["state_statistics"]["position_mean"][2] == pytest.approx(
        np.mean([1.0 + 0.02 * k for k in range(SAMPLES)])
    )


@pytest.mark.parametrize("case", ["missing", "not_a_bag", "not_an_mcap", "bad_metadata"])
def test_inspect_error_paths_are_one_line(recorded, tmp_path, case):
    bag, _, _, _ = recorded
    target = tmp_path / case
    if case == "not_a_bag":
        target.mkdir()
        (target / "notes.txt").write_text("hello")
    elif case == "not_an_mcap":
        shutil.copytree(bag, target)
        (target / "flight.mcap").write_bytes(b"not an mcap file at all")
    elif case == "bad_metadata":
        shutil.copytree(bag, target)
        (target / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    result = run_inspect(str(target))
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("modquad-inspect: error:"), result.stderr


def test_inspect_reads_a_truncated_bag_and_says_what_it_recovered(recorded, tmp_path):
    """A bag cut in the middle of its MCAP (what a crash leaves): the complete chunks are read, the
    report says how many messages survived, and the bag itself is only changed by --recover.
    """
    from modquad_sim.bag_recovery import scan_mcap

    bag, messages, _, _ = recorded
    target = tmp_path / "truncated"
    shutil.copytree(bag, target)
    mcap = target / "flight.mcap"
    data_end = scan_mcap(mcap).data_end  # where the summary starts
    mcap.write_bytes(mcap.read_bytes()[: data_end - 1])  # the last record torn, no summary
    cut = mcap.read_bytes()
    result = run_inspect(str(target), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    recovery = report["recovery"]
    total = sum(len(m) for m in messages.values())
    assert recovery["repaired_files"] == ["flight.mcap"] and recovery["dropped_bytes"] > 0
    assert 0 < recovery["messages"] == report["bag"]["message_count"] <= total
    assert recovery["listed_before"] == total
    assert mcap.read_bytes() == cut
    repaired = run_inspect(str(target), "--recover")
    assert repaired.returncode == 0
    assert f"recovered {recovery['messages']} messages" in repaired.stdout
    with rosbags_highlevel.AnyReader([target]) as reader:
        assert reader.message_count == recovery["messages"]


def test_recorder_refuses_to_overwrite(start_executable, tmp_path):
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "keep.txt").write_text("precious")
    recorder = start_executable(
        "modquad_sim", "recorder", "--ros-args", "-p", f"output:={existing}"
    )
    recorder.popen.wait(timeout=READY_TIMEOUT)
    assert recorder.popen.returncode == 2
    assert "already exists" in recorder.output() and "Traceback" not in recorder.output()
    assert sorted(os.listdir(existing)) == ["keep.txt"]


def test_recorder_closes_the_bag_on_sigterm(start_executable, ros, tmp_path):
    bag = tmp_path / "term"
    recorder = start_executable(
        "modquad_sim",
        "recorder",
        "--ros-args",
        "-p",
        f"output:={bag}",
        "-p",
        "topics:=[/term_test]",
        "-p",
        "types:=[/term_test=nav_msgs/msg/Odometry]",
    )
    assert recorder.wait_for_output("recording", READY_TIMEOUT), recorder.output()
    publisher = ros.node.create_publisher(Odometry, "/term_test", 10)
    assert ros.spin_until(lambda: publisher.get_subscription_count() >= 1, READY_TIMEOUT)
    for _ in range(3):
        publisher.publish(Odometry())
    assert all_acknowledged([publisher]), recorder.output()
    os.kill(recorder.pid, signal.SIGTERM)
    assert recorder.popen.wait(timeout=READY_TIMEOUT) == 0, recorder.output()
    ros.node.destroy_publisher(publisher)
    assert "Traceback" not in recorder.output()
    with rosbags_highlevel.AnyReader([bag]) as reader:
        assert reader.message_count == 3
        assert [c.topic for c in reader.connections] == ["/term_test"]


def test_recorder_resolves_an_unknown_topic_type_from_the_graph(start_executable, ros, tmp_path):
    from std_msgs.msg import String

    bag = tmp_path / "graph"
    recorder = start_executable(
        "modquad_sim",
        "recorder",
        "--ros-args",
        "-p",
        f"output:={bag}",
        "-p",
        "topics:=[/graph_test]",
    )
    assert recorder.wait_for_output("type from the graph pending: /graph_test", READY_TIMEOUT), (
        recorder.output()
    )
    publisher = ros.node.create_publisher(String, "/graph_test", 10)
    assert ros.spin_until(lambda: publisher.get_subscription_count() >= 1, READY_TIMEOUT), (
        recorder.output()
    )
    sent = [String(data=f"hello {i}") for i in range(4)]
    for msg in sent:
        publisher.publish(msg)
    assert all_acknowledged([publisher]), recorder.output()
    assert recorder.stop() == 0, recorder.output()
    ros.node.destroy_publisher(publisher)
    assert "recording /graph_test as std_msgs/msg/String (from the graph)" in recorder.output()
    with rosbags_highlevel.AnyReader([bag]) as reader:
        (connection,) = reader.connections
        assert connection.msgtype == "std_msgs/msg/String"
        assert [
            reader.deserialize(raw, connection.msgtype).data for _, _, raw in reader.messages()
        ] == [m.data for m in sent]


def test_cdr_stamp_is_read_from_the_serialised_bytes_in_either_byte_order():
    from modquad_sim.bag_io import cdr_stamp_ns

    odom = Odometry()
    stamp(odom, 12 * 1_000_000_000 + 345_678_901)
    assert cdr_stamp_ns(serialize_message(odom)) == 12_345_678_901  # rclpy writes little-endian
    big_endian = bytes(4) + (-3).to_bytes(4, "big", signed=True) + (7).to_bytes(4, "big")
    assert cdr_stamp_ns(big_endian) == -3 * 1_000_000_000 + 7
