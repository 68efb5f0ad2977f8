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
  and the publish rate achieved (a Python publisher may not reach the asked one);
* **recorder designs side by side** (``--compare``, or ``--compare-only`` for this alone): each
  design of :data:`DESIGNS` (executor, subscription depth, the middleware's reader cap, a
  writer thread, a take-all loop: ``recorder_candidates.py``) records a sustained stream
  (``--sustained-rate`` Hz for ``--sustained-seconds`` s; the issue's 4,000 msg/s for 60 s)
  and, in a fresh process, a burst (``--burst-messages`` published back to back), both from
  a publisher of the flight nodes' depth (10, reliable); the designs take turns within each
  round. Printed per design: recorded / published (median and every run), the recorder's CPU
  per message (publishing, draining and closing included), its peak RSS, and the 1-min load.

Each figure is the median over ``--runs`` runs. The machine is shared and noisy: read the figures
as orders of magnitude, compare within one run. DDS stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on ROS_DOMAIN_ID (default 33).

Usage::

    source ros2_ws/env.sh
    python benchmarks/bench_recorder.py [--runs 3] [--kill-after 1,5,30] [--rates 1000,3000,10000]
    nice -n 10 python benchmarks/bench_recorder.py --compare-only [--designs before,shipped]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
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

from bench_sim import cpu_seconds  # noqa: E402  (benchmarks/ is this script's directory)
from nav_msgs.msg import Odometry  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from modquad_sim.bag_recovery import recover_bag  # noqa: E402
from modquad_sim.recorder import DEFAULT_QUEUE_DEPTH, DEFAULT_SYNC_PERIOD  # noqa: E402

TOPIC = "/bench_recorder"  # prefix of the per-run topics
QUEUE_DEPTH = 100  # the survival and loss runs' publisher depth (the recorder's before 16)
FLIGHT_PUBLISHER_DEPTH = 10  # the flight nodes' publishers (simulator_node, controller_node)
READY_TIMEOUT = 30.0  # s
ACK_TIMEOUT = 60.0  # s for the recorder's readers to acknowledge what was published
CANDIDATES_SCRIPT = Path(__file__).resolve().with_name("recorder_candidates.py")


@dataclass(frozen=True)
class Design:
    """One recorder design: the shipped node or a candidate of recorder_candidates.py, its
    subscription depth, executor (MODQUAD_EXECUTOR; None = the node's default, events) and
    whether the middleware's reader cap (Fast DDS: 5,000 messages) is kept.
    """

    description: str
    queue_depth: int
    candidate: str | None = None
    executor: str | None = None
    keep_reader_cap: bool = False

    def command(self) -> list[str]:
        if self.candidate is None:
            return [recorder_executable()]
        return [sys.executable, str(CANDIDATES_SCRIPT), self.candidate]

    def environment(self) -> dict:
        env = dict(os.environ)
        env.pop("MODQUAD_EXECUTOR", None)
        if self.executor is not None:
            env["MODQUAD_EXECUTOR"] = self.executor
        if self.keep_reader_cap:  # Fast DDS's built-in XML defaults: reader_limits stands back
            env["SKIP_DEFAULT_XML"] = "1"
        return env


#: The designs ``--compare`` measures (``--designs`` picks some).
DESIGNS = {
    "single_threaded_100": Design(
        "SingleThreadedExecutor, depth 100 (the recorder before issue 19)",
        100,
        executor="single_threaded",
        keep_reader_cap=True,
    ),
    "before": Design("events executor, depth 100 (main before this)", 100, keep_reader_cap=True),
    "depth_5000": Design("events, depth 5,000 (= Fast DDS's cap)", 5000, keep_reader_cap=True),
    "depth_capped": Design(
        f"events, depth {DEFAULT_QUEUE_DEPTH:,}, Fast DDS cap kept (holds 5,000)",
        DEFAULT_QUEUE_DEPTH,
        keep_reader_cap=True,
    ),
    "shipped": Design(
        f"events, depth {DEFAULT_QUEUE_DEPTH:,}, reader cap lifted (the shipped recorder)",
        DEFAULT_QUEUE_DEPTH,
    ),
    "writer_thread": Design(
        "shipped + writer thread (callbacks only queue)",
        DEFAULT_QUEUE_DEPTH,
        candidate="writer_thread",
    ),
    "take_all_single": Design(
        "SingleThreadedExecutor + take-all per wake-up, shipped depth and cap",
        DEFAULT_QUEUE_DEPTH,
        candidate="take_all",
        executor="single_threaded",
    ),
}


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

    def __init__(
        self,
        node,
        work: Path,
        name: str,
        design: Design | None = None,
        publisher_depth: int = QUEUE_DEPTH,
    ) -> None:
        self.bag = work / name
        # a topic of its own: a killed recorder's ghost reader lingers in discovery
        topic = f"{TOPIC}_{name.replace('.', '_').replace('+', '_')}"
        self.log = open(work / f"{name}.log", "w")
        command = design.command() if design else [recorder_executable()]
        depth = ["-p", f"queue_depth:={design.queue_depth}"] if design else []
        self.process = subprocess.Popen(
            [
                *command,
                "--ros-args",
                "-p",
                f"output:={self.bag}",
                "-p",
                f"topics:=[{topic}]",
                "-p",
                f"types:=[{topic}=nav_msgs/msg/Odometry]",
                *depth,
                *RECORDER_ARGS,
            ],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**(design.environment() if design else os.environ), "PYTHONUNBUFFERED": "1"},
        )
        qos = QoSProfile(depth=publisher_depth, reliability=ReliabilityPolicy.RELIABLE)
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

    def stop_measured(self) -> tuple[float, float]:
        """SIGINT the recorder (it drains, closes the bag) and reap it: (CPU s of its whole
        life, peak RSS MiB).
        """
        self.process.send_signal(signal.SIGINT)
        _, status, usage = os.wait4(self.process.pid, 0)
        self.process.returncode = os.waitstatus_to_exitcode(status)
        return usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024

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


def recorded_count(bag: Path) -> int:
    with AnyReader([bag]) as reader:
        return reader.message_count


def design_run(node, work: Path, name: str, design: Design, mode: str | int, args) -> dict:
    """One recording of ``design``: the sustained stream, or a burst of ``mode`` messages
    published back to back. Returns recorded,
    published, publish rate (Hz), recorder CPU us per message from the first message on
    (draining and closing included), peak RSS (MiB) and the recorder's exit code.
    """
    from rclpy.duration import Duration

    recording = Recording(
        node, work, f"{mode}_{name}", design, publisher_depth=args.publisher_depth
    )
    try:
        cpu_before = cpu_seconds(recording.process.pid)
        start = time.perf_counter()
        if mode == "sustained":
            recording.publish_for(args.sustained_seconds, args.sustained_rate)
        else:  # back to back: every message due at once
            recording.publish_for(int(mode) / 1e9, 1e9)
        rate = len(recording.sent_ns) / (time.perf_counter() - start)
        # the readers hold (or have lost) every message once acknowledged; SIGINT drains them
        recording.publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        cpu_total, rss = recording.stop_measured()
    finally:
        recording.close()
    published = len(recording.sent_ns)
    return {
        "recorded": recorded_count(recording.bag),
        "published": published,
        "rate": rate,
        "cpu_us": (cpu_total - cpu_before) / published * 1e6,
        "rss": rss,
        "code": recording.process.returncode,
    }


def compare(node, work: Path, names: list[str], args) -> None:
    """Every design of ``names`` on the sustained stream and the burst, taking turns."""
    print(
        f"recorder designs: sustained {args.sustained_rate:g} Hz for {args.sustained_seconds:g} s "
        f"and bursts of {args.burst_messages} messages back to back, nav_msgs/Odometry, "
        f"publisher reliable depth {args.publisher_depth}, {args.runs} rounds (medians)"
    )
    modes: list[str | int] = ["sustained", *(int(b) for b in args.burst_messages.split(","))]
    results: dict = {(n, m): [] for n in names for m in modes}
    loads = [os.getloadavg()[0]]
    wall = time.perf_counter()
    for run in range(args.runs):
        order = names[run % len(names) :] + names[: run % len(names)]  # rotate: load alike
        for mode in modes:
            for name in order:
                results[(name, mode)].append(
                    design_run(node, work, f"{name}_{run}", DESIGNS[name], mode, args)
                )
                loads.append(os.getloadavg()[0])
    print(
        f"  wall {time.perf_counter() - wall:.0f} s, 1-min load {min(loads):.2f}-{max(loads):.2f}"
    )
    for name in names:
        print(f"  {name}: {DESIGNS[name].description}")
        for mode in modes:
            runs = results[(name, mode)]
            label = mode if mode == "sustained" else f"burst {mode}"
            kept = statistics.median(r["recorded"] / r["published"] for r in runs)
            detail = ", ".join(f"{r['recorded']}/{r['published']}" for r in runs)
            failed = [r["code"] for r in runs if r["code"]]
            print(
                f"    {label:11s}: kept {100 * kept:6.2f} % [{detail}]; publish "
                f"{statistics.median(r['rate'] for r in runs):6.0f} Hz; recorder CPU "
                f"{statistics.median(r['cpu_us'] for r in runs):5.1f} us/msg, peak RSS "
                f"{statistics.median(r['rss'] for r in runs):4.0f} MiB"
                + (f"; exit codes {failed}" if failed else "")
            )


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
    parser.add_argument("--compare", action="store_true", help="also the designs side by side")
    parser.add_argument("--compare-only", action="store_true", help="only the designs")
    parser.add_argument(
        "--designs", default=",".join(DESIGNS), help=f"designs to compare, of {list(DESIGNS)}"
    )
    parser.add_argument("--sustained-rate", type=float, default=4000.0, help="Hz")
    parser.add_argument("--sustained-seconds", type=float, default=60.0, help="s")
    parser.add_argument(
        "--burst-messages", default="5000,20000", help="sizes of the bursts, messages"
    )
    parser.add_argument(
        "--publisher-depth", type=int, default=FLIGHT_PUBLISHER_DEPTH, help="of the designs' runs"
    )
    args = parser.parse_args()
    names = [n.strip() for n in args.designs.split(",") if n.strip()]
    unknown = [n for n in names if n not in DESIGNS]
    if unknown:
        parser.error(f"unknown designs {unknown}; choose from {list(DESIGNS)}")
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
            if args.compare_only:
                compare(node, work, names, args)
                return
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
                f"publisher depth {QUEUE_DEPTH}, the recorder's default queue_depth "
                f"(this tree's: {DEFAULT_QUEUE_DEPTH}), "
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
            if args.compare:
                compare(node, work, names, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
