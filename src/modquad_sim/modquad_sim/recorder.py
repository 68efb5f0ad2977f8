"""recorder: records topics, serialised (CDR) exactly as received, into a rosbag2 bag (MCAP).

``ros2 bag record`` is not installable from PyPI; this node writes the same format with the
pure-Python ``rosbags`` library, so ``ros2 bag info/play``, Foxglove and ``modquad-inspect`` read
its bags. Each message is stored with its receive time (the node clock: wall time, or sim time
with ``use_sim_time:=true``). The bag carries the full message definitions (custom types from
the installed ``share/<pkg>/msg`` files) and each topic's offered QoS, so ``ros2 bag play``
re-publishes /flight_structure latched.

Parameters:
* ``topics`` (string[]): topics to record (default: the modquad graph of DESIGN.md).
* ``types`` (string[]): ``"topic=pkg/msg/Type"`` entries fixing a topic's type. Otherwise the
  type is the DESIGN.md one for the default topic names, else resolved from the ROS graph once
  a publisher appears.
* ``latched_topics`` (string[]): topics subscribed reliable + transient local (default
  /flight_structure, /structure_markers, /controller_node/status), so a message published
  before the recorder started is still recorded.
* ``output`` (string): bag directory; "" = ``modquad_<date>-<time>`` in the working directory.
  An existing path is never overwritten: the node exits with a message instead.
* ``queue_depth`` (int): subscription history depth, messages per topic (default
  :data:`DEFAULT_QUEUE_DEPTH`): what the recorder can fall behind by before a reliable stream
  loses a message, e.g. while the machine is busy or a burst arrives. With Fast DDS the
  recorder lifts the middleware's own cap of 5,000 (:mod:`.reader_limits`), so the depth is
  the bound; memory grows only with what is actually queued.
* ``sync_period`` (s, wall): how often the bag is made durable (pending chunk written, file
  fsync'ed, metadata.yaml rewritten; :mod:`.bag_durability`). A SIGKILL or power loss costs
  at most the messages of the last period; ``modquad-inspect`` then recovers the rest.
* ``chunk_bytes`` (int): MCAP chunk bound, bytes (a chunk is also written at every sync).

Ctrl-C / SIGINT / SIGTERM close the bag cleanly (summary, footer, metadata.yaml) and exit 0.
metadata.yaml exists from the start and lists what was synced so far.
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib
import os
from pathlib import Path
import sys
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import WriterError

from modquad_common.errors import ModquadError
from modquad_common.ros.callback_guard import GuardedNode
from modquad_common.ros.node_main import spin_node
from modquad_common.ros.throttle import WARN_PERIOD

from .bag_durability import CHUNK_BYTES_RANGE, DEFAULT_CHUNK_BYTES, DurableWriter
from .bag_io import BagError, MessageTypes
from .reader_limits import lift_reader_history_cap, PROFILES_VARIABLE

#: The modquad graph (DESIGN.md): default topics and their types.
KNOWN_TYPES: dict[str, str] = {
    "/odom": "nav_msgs/msg/Odometry",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",
    "/module_commands": "modquad_msgs/msg/ModuleCommandArray",
    "/module_states": "modquad_msgs/msg/ModuleStateArray",
    "/flight_structure": "modquad_msgs/msg/FlightStructure",
    "/reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/wrench_cmd": "geometry_msgs/msg/WrenchStamped",
    "/structure_markers": "visualization_msgs/msg/MarkerArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    # the controller's flight phase, governor and allocation status (DESIGN amendment L-flight)
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/controller_node/status": "std_msgs/msg/String",
}
DEFAULT_TOPICS = list(KNOWN_TYPES)
RESOLVE_PERIOD = 0.5  # s (wall) between looks at the graph for topics of unknown type
#: Default s (wall) between syncs of the bag: the data a SIGKILL can cost.
DEFAULT_SYNC_PERIOD = 0.5
SYNC_PERIOD_RANGE = (0.05, 10.0)  # s
#: Default subscription depth, messages per topic: 5 s of a 4 kHz stream on one topic (a
#: lockstep flight at 5x real time records ~3,500 msg/s over ~8 topics), a 5,000-message burst
#: and more (benchmarks/bench_recorder.py --compare).
DEFAULT_QUEUE_DEPTH = 20_000
QUEUE_DEPTH_RANGE = (1, 100_000)  # messages


class RecorderSettingsError(ModquadError):
    """A recorder parameter is unusable (bad topic/type entry, existing output path)."""


@dataclass(frozen=True)
class RecorderSettings:
    """Checked settings: absolute topic names in order, fixed types, latched topics, output."""

    topics: tuple[str, ...]
    types: dict[str, str]
    latched: frozenset[str]
    output: Path
    queue_depth: int
    sync_period: float
    chunk_bytes: int


def default_output(now: float | None = None) -> str:
    """``modquad_YYYY_MM_DD-HH_MM_SS`` (local time), like ``ros2 bag record``'s default name."""
    return time.strftime("modquad_%Y_%m_%d-%H_%M_%S", time.localtime(now))


def parse_type_entries(entries: list[str], resolve) -> dict[str, str]:
    """``{"/topic": "pkg/msg/Type"}`` of ``"topic=pkg/msg/Type"`` entries (topic names passed
    through ``resolve``).
    """
    types = {}
    for entry in entries:
        topic, sep, typename = entry.partition("=")
        parts = typename.strip().split("/")
        if not sep or not topic.strip() or len(parts) != 3 or parts[1] != "msg" or not all(parts):
            raise RecorderSettingsError(
                f"types entry {entry!r} must look like 'topic=pkg/msg/Type'"
            )
        types[resolve(topic.strip())] = typename.strip()
    return types


def message_class(typename: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    package, _, name = typename.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise RecorderSettingsError(
            f"message type {typename!r} is not importable (package not built / sourced?)"
        ) from None


def _qos_time(duration) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
    return QosTime(2**31 - 1, 2**32 - 1) if sec >= 2**31 - 1 else QosTime(sec, nsec)


def bag_qos(profile: QoSProfile) -> Qos:
    """Rosbags Qos of an rclpy QoSProfile (the enums share the rmw numbering)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _string_array(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=True)


class RecorderNode(GuardedNode):
    """Subscribes raw (serialised) to each topic once its type is known, writes every message."""

    def __init__(self) -> None:
        super().__init__("recorder")
        self.declare_parameter("topics", DEFAULT_TOPICS, _string_array("topics to record"))
        self.declare_parameter(
            "types",
            Parameter.Type.STRING_ARRAY,
            _string_array("'topic=pkg/msg/Type' entries (optional)"),
        )
        self.declare_parameter(
            "latched_topics",
            ["/flight_structure", "/structure_markers", "/controller_node/status"],
            _string_array("topics subscribed reliable + transient local"),
        )
        self.declare_parameter(
            "output", "", _string_array("bag directory; '' = modquad_<date>-<time>")
        )
        self.declare_parameter(
            "queue_depth",
            DEFAULT_QUEUE_DEPTH,
            ParameterDescriptor(
                description="subscription history depth, messages per topic: how far the "
                "recorder may fall behind before a message is lost",
                read_only=True,
                integer_range=[
                    IntegerRange(
                        from_value=QUEUE_DEPTH_RANGE[0], to_value=QUEUE_DEPTH_RANGE[1], step=1
                    )
                ],
            ),
        )
        self.declare_parameter(
            "sync_period",
            DEFAULT_SYNC_PERIOD,
            ParameterDescriptor(
                description="s (wall) between syncs (chunk written, fsync, metadata.yaml): "
                "what a SIGKILL can cost",
                read_only=True,
                floating_point_range=[
                    FloatingPointRange(
                        from_value=SYNC_PERIOD_RANGE[0], to_value=SYNC_PERIOD_RANGE[1], step=0.0
                    )
                ],
            ),
        )
        self.declare_parameter(
            "chunk_bytes",
            DEFAULT_CHUNK_BYTES,
            ParameterDescriptor(
                description="bytes, MCAP chunk bound (a chunk is also written at every sync)",
                read_only=True,
                integer_range=[
                    IntegerRange(
                        from_value=CHUNK_BYTES_RANGE[0], to_value=CHUNK_BYTES_RANGE[1], step=1
                    )
                ],
            ),
        )
        self.settings = self._settings()
        self.types = MessageTypes()
        for typename in self.settings.types.values():
            self.types.definition(typename)  # fail now, not at the first message
            message_class(typename)
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = dict.fromkeys(self.settings.topics, 0)
        self.subscribed: dict[str, str] = {}
        self.warned: set[str] = set()
        for topic in self.settings.topics:
            if topic in self.settings.types:
                self._subscribe(topic, self.settings.types[topic])
        self.resolve_timer = self.create_timer(RESOLVE_PERIOD, self._resolve)
        self._resolve()
        # opened last: nothing above can leave a half-written bag behind; no callback runs
        # before the node is spun
        self.writer = DurableWriter(self.settings.output, chunk_bytes=self.settings.chunk_bytes)
        self.writer.open()  # metadata.yaml from the start
        # steady clock: syncs go on while sim time (use_sim_time) stands still
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.sync_timer = self.create_timer(self.settings.sync_period, self._sync, clock=steady)
        waiting = [t for t in self.settings.topics if t not in self.subscribed]
        self.get_logger().info(
            f"recording {len(self.settings.topics)} topics to {self.settings.output}"
            + (f" (type from the graph pending: {', '.join(waiting)})" if waiting else "")
        )

    def _settings(self) -> RecorderSettings:
        value = self.get_parameter
        topics = tuple(
            dict.fromkeys(self.resolve_topic_name(t) for t in value("topics").value if t.strip())
        )
        if not topics:
            raise RecorderSettingsError("topics is empty: nothing to record")
        try:
            entries = list(value("types").value)
        except ParameterUninitializedException:
            entries = []
        types = {t: KNOWN_TYPES[t] for t in topics if t in KNOWN_TYPES}
        types.update(parse_type_entries(entries, self.resolve_topic_name))
        output = Path(value("output").value or default_output()).expanduser()
        if output.exists():
            raise RecorderSettingsError(
                f"output {str(output)!r} already exists: "
                "not overwriting it (choose another 'output')"
            )
        latched = frozenset(
            self.resolve_topic_name(t) for t in value("latched_topics").value if t.strip()
        )
        return RecorderSettings(
            topics,
            types,
            latched,
            output,
            int(value("queue_depth").value),
            float(value("sync_period").value),
            int(value("chunk_bytes").value),
        )

    def _qos(self, topic: str) -> QoSProfile:
        durability = (
            DurabilityPolicy.TRANSIENT_LOCAL
            if topic in self.settings.latched
            else DurabilityPolicy.VOLATILE
        )
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.settings.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=durability,
        )

    def _subscribe(self, topic: str, typename: str):
        """Subscribe raw (serialised bytes, no deserialisation) to ``topic``; the subscription."""
        subscription = self.create_subscription(
            message_class(typename),
            topic,
            lambda data, topic=topic: self._on_message(topic, data),
            self._qos(topic),
            raw=True,
        )
        self.subscribed[topic] = typename
        return subscription

    def _resolve(self) -> None:
        """Subscribe to the topics whose type has appeared in the graph; warn once about topics
        whose publishers use another type than the one recorded.
        """
        graph = dict(self.get_topic_names_and_types())
        for topic in self.settings.topics:
            offered = graph.get(topic, [])
            if topic not in self.subscribed:
                if len(offered) == 1:
                    try:
                        self.types.definition(offered[0])
                        self._subscribe(topic, offered[0])
                        self.get_logger().info(
                            f"recording {topic} as {offered[0]} (from the graph)"
                        )
                    except ModquadError as error:
                        self._warn_once(topic, f"cannot record {topic}: {error}")
                elif len(offered) > 1:
                    self._warn_once(
                        topic,
                        f"{topic} has several types {offered}: set one in the 'types' parameter",
                    )
            elif offered and self.subscribed[topic] not in offered:
                self._warn_once(
                    topic,
                    f"{topic} is published as {offered}, recording it as {self.subscribed[topic]}",
                )
        if all(t in self.subscribed for t in self.settings.topics):
            self.resolve_timer.cancel()

    def _warn_once(self, topic: str, text: str) -> None:
        if topic not in self.warned:
            self.warned.add(topic)
            self.get_logger().warning(text)

    def _connection(self, topic: str):
        typename = self.subscribed[topic]
        msgdef, rihs01 = self.types.definition(typename)
        offered = [bag_qos(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]
        return self.writer.add_connection(
            topic,
            typename,
            msgdef=msgdef,
            rihs01=rihs01,
            offered_qos_profiles=offered or [bag_qos(self._qos(topic))],
        )

    def _on_message(self, topic: str, data: bytes) -> None:
        self._record(topic, self.get_clock().now().nanoseconds, data)

    def _record(self, topic: str, stamp: int, data: bytes) -> None:
        """Write one serialised message received at ``stamp`` (ns, node clock)."""
        try:
            connection = self.connections.get(topic)
            if connection is None:
                connection = self.connections[topic] = self._connection(topic)
            self.writer.write(connection, stamp, data)
        except (WriterError, BagError, OSError) as error:  # a full disk must not stop the node
            self.get_logger().error(
                f"cannot record a message on {topic}: {error}", throttle_duration_sec=WARN_PERIOD
            )
            return
        self.counts[topic] += 1

    def _sync(self) -> None:
        """Make what was received durable; a failing disk is reported, recording goes on (the
        next sync retries).
        """
        try:
            self.writer.sync(wait=False)  # fsync + metadata off the executor thread
        except OSError as error:
            self.get_logger().error(
                f"cannot sync the bag: {error}", throttle_duration_sec=WARN_PERIOD
            )

    def drain(self) -> None:
        """Write the messages the subscriptions hold but have not delivered yet: a stop signal
        ends the spin between two callbacks, so without this a Ctrl-C drops what is queued.
        """
        for subscription in self.subscriptions:
            with subscription.handle:
                take = subscription.handle.take_message
                while (taken := take(subscription.msg_type, subscription.raw)) is not None:
                    subscription.callback(taken[0])

    def close(self) -> None:
        """Write what is queued, close the bag (summary, footer, metadata.yaml), log what was
        recorded.
        """
        self.sync_timer.cancel()
        self.drain()
        self.writer.close()
        silent = [t for t, c in self.counts.items() if c == 0]
        self.get_logger().info(
            f"bag closed: {self.settings.output} ({sum(self.counts.values())} messages)"
            + (f"; nothing received on {', '.join(silent)}" if silent else "")
        )


def _close_bag(node: RecorderNode) -> int:
    try:
        node.close()
    except (WriterError, BagError, OSError) as error:
        print(f"recorder: could not close the bag: {error}", file=sys.stderr, flush=True)
        return 1
    return 0


def run_recorder(make_node=RecorderNode, args: list[str] | None = None) -> int:
    """Spin a recorder node made by ``make_node`` until a stop signal, then close its bag.

    The DDS readers' history cap is lifted first (:mod:`.reader_limits`): it must be in the
    environment when the node's participant is created.
    """
    profile = lift_reader_history_cap(QUEUE_DEPTH_RANGE[1])

    def forget_profile() -> None:
        if profile is not None:
            profile.unlink(missing_ok=True)
            os.environ.pop(PROFILES_VARIABLE, None)

    def make():
        try:
            return make_node()
        finally:  # the middleware read it when the node's participant was created
            forget_profile()

    try:
        return spin_node(
            make, "recorder", args, startup_errors=(WriterError, OSError), on_stop=_close_bag
        )
    finally:  # also when the node was never made (bad arguments, rclpy.init failing)
        forget_profile()


def main(args: list[str] | None = None) -> int:
    """Record until SIGINT / SIGTERM / shutdown, then close the bag; exit 0 (2 on bad settings)."""
    return run_recorder(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
