"""The recorder over real DDS: what survives a SIGKILL, and what it loses at high publish rates.

Runs the installed ``recorder`` (ros2_ws/install, after ``bash ros2_ws/bootstrap.sh``) as a
subprocess and publishes numbered nav_msgs/Odometry messages (header stamp = sequence number)
from this process with rclpy:

* **survival after SIGKILL** at 1, 5 and 30 s of recording (``--kill-after``): messages published
  at ``--rate`` Hz, the recorder SIGKILLed, the bag recovered with :func:`recover_bag` (what
  ``modquad-inspect`` does); prints recovered / published and the data lost at the end, i.e. the
  kill time minus the receive time of the last message recovered (s);
* **loss at 1, 3 and 10 kHz** (``--rates``): ``--burst-seconds`` s of messages paced at each rate,
  the recorder stopped cleanly (SIGINT) after the stream drained; prints recorded / published
  and the publish rate achieved (a Python publisher may not reach the asked one).

Each figure is the median over ``--runs`` runs. The machine is shared and noisy: read the figures
as orders of magnitude, compare within one run. DDS stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on ROS_DOMAIN_ID (default 33).

Usage::

    source ros2_ws/env.sh
    python benchmarks/bench_recorder.py [--runs 3] [--kill-after 1,5,30] [--rates 1000,3000,10000]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "33")

from nav_msgs.msg import Odometry  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from modquad_sim.bag_recovery import recover_bag  # noqa: E402
from modquad_sim.recorder import DEFAULT_SYNC_PERIOD  # noqa: E402

TOPIC = "/bench_recorder"  # prefix of the per-run topics
QUEUE_DEPTH = 100  # the recorder's default subscription depth; the publisher uses the same
READY_TIMEOUT = 30.0  # s


RECORDER: list[str] = []  # --recorder: another build's executable, for a comparison
RECORDER_ARGS: list[str] = []  # --sync-period / --chunk-bytes overrides


def recorder_executable() -> str:
    if RECORDER:
        return RECORDER[0]
    for prefix in [
        Path(__file__).resolve().parent.parent / "ros2_ws" / "install" / "modquad_sim"
    ] + [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]:
        candidate = prefix / "lib" / "modquad_sim" / "recorder"
        if candidate.is_file():
            return str(candidate)
    sys.exit(
        "bench_recorder: the recorder is not installed "
        "(bash ros2_ws/bootstrap.sh; source ros2_ws/env.sh)"
    )


class Recording:
    """A recorder process writing ``TOPIC`` to a new bag, and a publisher feeding it."""

    def __init__(self, node, work: Path, name: str) -> None:
        self.bag = work / name
        # a topic of its own: a killed recorder's ghost reader lingers in discovery
        topic = f"{TOPIC}_{name.replace('.', '_')}"
        self.log = open(work / f"{name}.log", "w")
        self.process = subprocess.Popen(
            [
                recorder_executable(),
                "--ros-args",
                "-p",
                f"output:={self.bag}",
                "-p",
                f"topics:=[{topic}]",
                "-p",
                f"types:=[{topic}=nav_msgs/msg/Odometry]",
                *RECORDER_ARGS,
            ],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        qos = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.node = node
        self.publisher = node.create_publisher(Odometry, topic, qos)
        deadline = time.monotonic() + READY_TIMEOUT
        while self.publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline or self.process.poll() is not None:
                self.close()
                sys.exit(
                    f"bench_recorder: the recorder did not subscribe (log: {work / name}.log)"
                )
            time.sleep(0.01)
        time.sleep(0.5)  # let the recorder's first sync happen before the clock starts
        self.message = Odometry(child_frame_id="structure")
        self.sent_ns: list[int] = []

    def publish_for(self, seconds: float, rate: float) -> None:
        """Publish numbered messages paced at ``rate`` Hz for ``seconds`` s: every message due
        is sent, then the publisher sleeps until the next one is (no busy wait taking a core).
        """
        start = time.perf_counter()
        first = len(self.sent_ns)
        for k in range(first, first + round(seconds * rate)):
            wait = start + (k - first) / rate - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            self.message.header.stamp.sec, self.message.header.stamp.nanosec = divmod(
                k, 1_000_000_000
            )
            self.publisher.publish(self.message)
            self.sent_ns.append(time.time_ns())

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.node.destroy_publisher(self.publisher)
        self.log.close()


def survival(
    node, work: Path, kill_after: float, rate: float, run: int
) -> tuple[float, float, int, int]:
    """(recovered fraction, s of data lost at the end, recovered, published) of one killed run."""
    recording = Recording(node, work, f"kill_{kill_after:g}s_{run}")
    recording.publish_for(kill_after, rate)
    killed_ns = time.time_ns()
    os.kill(recording.process.pid, signal.SIGKILL)
    recording.process.wait()
    recording.close()
    recovery = recover_bag(recording.bag)
    with AnyReader([recording.bag]) as reader:
        last_ns = max((t for _, t, _ in reader.messages()), default=None)
    published = len(recording.sent_ns)
    lost_tail = (killed_ns - last_ns) * 1e-9 if last_ns is not None else float("inf")
    return recovery.messages / published, lost_tail, recovery.messages, published


def loss(node, work: Path, rate: float, seconds: float, run: int) -> tuple[float, float, int, int]:
    """(lost fraction, achieved publish rate Hz, recorded, published) of one clean run."""
    recording = Recording(node, work, f"rate_{rate:g}_{run}")
    start = time.perf_counter()
    recording.publish_for(seconds, rate)
    achieved = len(recording.sent_ns) / (time.perf_counter() - start)
    time.sleep(2.0)  # drain: the reliable stream delivers what its history still holds
    recording.close()
    with AnyReader([recording.bag]) as reader:
        recorded = reader.message_count
    published = len(recording.sent_ns)
    return 1.0 - recorded / published, achieved, recorded, published


def writer_cost(work: Path, messages: int = 50_000) -> dict[str, float]:
    """Us per 724-byte message written (no DDS): rosbags' Writer vs DurableWriter with a
    background sync every 500 messages (about 0.5 s at 1 kHz).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from modquad_sim.bag_durability import DurableWriter
    from modquad_sim.bag_io import MessageTypes

    msgdef, digest = MessageTypes().definition("nav_msgs/msg/Odometry")
    data = bytes(724)
    costs = {}
    for name in ("rosbags Writer", "DurableWriter"):
        path = work / f"writer_{name.replace(' ', '_')}_{time.monotonic_ns()}"
        durable = name == "DurableWriter"
        writer = (
            DurableWriter(path)
            if durable
            else Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        )
        writer.open()
        connection = writer.add_connection(
            "/x", "nav_msgs/msg/Odometry", msgdef=msgdef, rihs01=digest
        )
        start = time.perf_counter()
        for k in range(messages):
            writer.write(connection, k, data)
            if durable and k % 500 == 499:
                writer.sync(wait=False)
        costs[name] = (time.perf_counter() - start) / messages * 1e6
        writer.close()
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--kill-after", default="1,5,30", help="s of recording before the SIGKILL")
    parser.add_argument("--rate", type=float, default=1000.0, help="Hz of the survival runs")
    parser.add_argument("--rates", default="1000,3000,10000", help="Hz of the loss runs")
    parser.add_argument(
        "--burst-seconds", type=float, default=2.0, help="s of publishing per loss run"
    )
    parser.add_argument(
        "--recorder", help="recorder executable to measure instead of this tree's (e.g. main's)"
    )
    parser.add_argument("--skip-survival", action="store_true", help="only the loss runs")
    parser.add_argument("--sync-period", type=float, help="s, the recorder's sync_period")
    parser.add_argument("--chunk-bytes", type=int, help="the recorder's chunk_bytes")
    args = parser.parse_args()
    if args.recorder:
        RECORDER.append(args.recorder)
    if args.sync_period is not None:
        RECORDER_ARGS.extend(["-p", f"sync_period:={args.sync_period}"])
    if args.chunk_bytes is not None:
        RECORDER_ARGS.extend(["-p", f"chunk_bytes:={args.chunk_bytes}"])
    rclpy.init()
    node = rclpy.create_node("bench_recorder")
    try:
        with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
            work = Path(tmp)
            print(f"recorder: {recorder_executable()} {' '.join(RECORDER_ARGS)}")
            costs = [writer_cost(work) for _ in range(args.runs)]
            print(
                "bag writer cost per message (no DDS), median of runs: "
                + ", ".join(
                    f"{name} {statistics.median(c[name] for c in costs):.1f} us"
                    for name in costs[0]
                )
            )
            if not args.skip_survival:
                print(
                    f"recorder survival after SIGKILL: {args.rate:g} Hz of nav_msgs/Odometry, "
                    "sync_period "
                    f"{args.sync_period or DEFAULT_SYNC_PERIOD:g} s, median of {args.runs} runs"
                )
            for kill_after in (
                [] if args.skip_survival else (float(x) for x in args.kill_after.split(","))
            ):
                runs = [survival(node, work, kill_after, args.rate, r) for r in range(args.runs)]
                fraction = statistics.median(r[0] for r in runs)
                tail = statistics.median(r[1] for r in runs)
                worst = max(r[1] for r in runs)
                detail = ", ".join(f"{r[2]}/{r[3]}" for r in runs)
                print(
                    f"  killed after {kill_after:4g} s: recovered {100 * fraction:5.1f} %, "
                    "data lost at the end "
                    f"{tail:.3f} s (worst {worst:.3f} s)  [recovered/published: {detail}]"
                )
            print(
                f"recorder loss at publish rates: {args.burst_seconds:g} s bursts, "
                f"queue depth {QUEUE_DEPTH}, "
                f"clean stop, median of {args.runs} runs"
            )
            for rate in (float(x) for x in args.rates.split(",")):
                runs = [loss(node, work, rate, args.burst_seconds, r) for r in range(args.runs)]
                lost = statistics.median(r[0] for r in runs)
                achieved = statistics.median(r[1] for r in runs)
                detail = ", ".join(f"{r[2]}/{r[3]}" for r in runs)
                print(
                    f"  {rate:7g} Hz (achieved {achieved:7.0f} Hz): lost {100 * lost:5.1f} %  "
                    f"[recorded/published: {detail}]"
                )
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
