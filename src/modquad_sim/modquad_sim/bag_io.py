"""rosbag2 bags with the pure-Python ``rosbags`` library (no rclpy): message definitions for
writing, and reading recorded topics back into numpy arrays.

Writing (:class:`MessageTypes`): a rosbag2 connection needs the full message definition and its
RIHS01 type hash. The standard Jazzy types come with rosbags; other packages' types (our
modquad_msgs) are parsed from the ``share/<pkg>/msg/<Name>.msg`` files of the installed packages
(found on AMENT_PREFIX_PATH), so bags carry their definitions and any reader (Foxglove,
``ros2 bag``, :func:`open_bag`) decodes them without our code.

Reading: :func:`open_bag` / :func:`bag_summary` / :func:`read_topic` turn every failure of a
missing, non-bag or corrupt path into :class:`BagError` with a one-line message; the
``*_series`` functions convert decoded messages into arrays sorted by header stamp (int ns).
Quaternions in the arrays keep the geometry_msgs order (x, y, z, w).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
import os
from pathlib import Path, PurePath
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosbags.typesys.base import Nodetype

from modquad_common import bounded_reader
from modquad_common.bounded_reader import display_path, load_yaml, read_text
from modquad_common.errors import ModquadError
from modquad_common.limits import quote
from modquad_common.stamps import duration_ns, NS_PER_S, stamp_ns

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
#: A message decoded by rosbags: an instance of a dataclass it builds at run time.
DecodedMessage = Any


class BagError(ModquadError):
    """A bag cannot be written or read: missing path, not a rosbag2 bag, corrupt content,
    unknown message type.
    """


# ---------------------------------------------------------------------------------- writing
def find_msg_file(typename: str, prefixes: Sequence[str] | None = None) -> Path | None:
    """The ``.msg`` file of ``pkg/msg/Name`` under ``<prefix>/share/<pkg>/msg/`` for the
    prefixes (default: AMENT_PREFIX_PATH), or None.
    """
    parts = typename.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        return None
    package, _, name = parts
    if prefixes is None:
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        candidate = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    return None


def _referenced_types(fields: Sequence[Any]) -> Iterator[str]:
    for _, (node, detail) in fields:
        if node == Nodetype.NAME:
            yield detail
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            inner_node, inner_detail = detail[0]
            if inner_node == Nodetype.NAME:
                yield inner_detail


class MessageTypes:
    """Message definitions and RIHS01 hashes for writing bags (rosbags typestore of ROS 2 Jazzy,
    extended on demand from installed ``.msg`` files).

    Parameters
    ----------
    find : typename -> path of its .msg file or None (default :func:`find_msg_file`).
    """

    def __init__(self, find: Callable[[str], Path | None] = find_msg_file) -> None:
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._find = find

    def _load(self, typename: str) -> None:
        pending, loaded = [typename], {}
        while pending:
            name = pending.pop()
            if name in loaded or name in self.typestore.fielddefs:
                continue
            path = self._find(name)
            if path is None:
                raise BagError(
                    f"no message definition for {name!r} "
                    "(not a ROS 2 Jazzy type, no installed share/*/msg file)"
                )
            try:
                types = get_types_from_msg(path.read_text(), name)
            except Exception as error:  # the parser's errors are of several kinds
                raise BagError(f"cannot parse {path}: {error}") from None
            loaded.update(types)
            for _, fields in types.values():
                pending.extend(_referenced_types(fields))
        self.typestore.register(loaded)

    def definition(self, typename: str) -> tuple[str, str]:
        """(message definition text, RIHS01 hash) of ``pkg/msg/Name``; raises :class:`BagError`."""
        if typename not in self.typestore.fielddefs:
            self._load(typename)
        msgdef, _ = self.typestore.generate_msgdef(typename, ros_version=2)
        return msgdef, self.typestore.hash_rihs01(typename)


# ---------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: receive (log) times, and the stamps the messages carry.

    Attributes
    ----------
    name, msgtype : topic name and ``pkg/msg/Name``.
    count : messages.
    first_ns, last_ns : receive times of the first / last message, ns (0 without messages).
    duration : (last - first), s.
    receive_rate : (count - 1) / duration, Hz of the receive clock (wall time unless the
        recorder ran on sim time; 0 when undefined).
    stamped : whether the type starts with a std_msgs/Header (or is rosgraph_msgs/Clock).
    stamp_duration : s between the earliest and the latest stamp (0 when not stamped).
    stamp_rate : (count - 1) / stamp_duration, Hz of the stamps' clock: the sim-time rate of a
        simulated stream (0 when not stamped or undefined).
    """

    name: str
    msgtype: str
    count: int
    first_ns: int
    last_ns: int
    duration: float
    receive_rate: float
    stamped: bool = False
    stamp_duration: float = 0.0
    stamp_rate: float = 0.0


@dataclass(frozen=True)
class BagSummary:
    """Path, storage, time span (receive times, ns and s) and topics of a bag."""

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    duration: float
    message_count: int
    topics: tuple[TopicSummary, ...]

    def topic(self, name: str) -> TopicSummary | None:
        """The topic called ``name`` (None when the bag has no such topic)."""
        return next((t for t in self.topics if t.name == name), None)


# ---------------------------------------------------------------------------------- files
#: Largest metadata.yaml read, bytes (a bag of 100 topics has ~60 kB; rosbags parses it again
#: with a pure-Python YAML loader, ~2 s per 100 kB on the shared machine).
MAX_BAG_METADATA_BYTES = 256 * 1024
#: Newest rosbag2 metadata version understood (Jazzy writes 9).
MAX_BAG_VERSION = 9
#: Storage plugins of the bags read here.
BAG_STORAGES = ("mcap", "sqlite3")
METADATA_FILE = "metadata.yaml"
#: What every refusal of a damaged metadata.yaml adds.
RECOVER_HINT = "modquad-inspect --recover rebuilds it from the MCAP"


def open_regular_file(path: Path) -> int:
    """A read-only descriptor of the regular file ``path``, opened without blocking and checked
    with fstat (:func:`modquad_common.bounded_reader.open_regular_file`); raises
    :class:`BagError`. The caller closes it.
    """
    return bounded_reader.open_regular_file(path, BagError)


def check_regular_file(path: Path) -> int:
    """The size in bytes of the regular file ``path`` (refused as in :func:`open_regular_file`)."""
    descriptor = open_regular_file(path)
    try:
        return os.fstat(descriptor).st_size
    finally:
        os.close(descriptor)


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def check_bag_metadata(document: object, bag: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a parsed metadata.yaml, checked for everything a
    reader uses (version 1..MAX_BAG_VERSION, a known storage, plain file names inside the bag,
    the topic list, counts, times); raises :class:`BagError` naming the first problem.
    """
    shown = display_path(bag / METADATA_FILE)

    def refuse(reason: str) -> BagError:
        return BagError(f"{shown}: {reason}; {RECOVER_HINT}")

    if not isinstance(document, dict) or not isinstance(
        document.get("rosbag2_bagfile_information"), dict
    ):
        raise refuse("not a rosbag2 metadata document (no rosbag2_bagfile_information mapping)")
    info = document["rosbag2_bagfile_information"]
    version = info.get("version")
    if not _is_count(version) or not 1 <= version <= MAX_BAG_VERSION:
        raise refuse(f"version must be an integer 1..{MAX_BAG_VERSION}, got {quote(version)}")
    if info.get("storage_identifier") not in BAG_STORAGES:
        raise refuse(
            f"storage_identifier must be one of {', '.join(BAG_STORAGES)}, got "
            f"{quote(info.get('storage_identifier'))}"
        )
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise refuse("relative_file_paths must be a non-empty list of file names")
    for name in files:
        relative = PurePath(name)
        if relative.is_absolute() or ".." in relative.parts or not relative.name:
            raise refuse(f"relative_file_paths names a file outside the bag: {quote(name)}")
    if "message_count" in info and not _is_count(info["message_count"]):
        raise refuse(f"message_count must be a count, got {quote(info['message_count'])}")
    for key, inner in (("duration", "nanoseconds"), ("starting_time", "nanoseconds_since_epoch")):
        value = info.get(key, {inner: 0})
        if not isinstance(value, dict) or not isinstance(value.get(inner), int):
            raise refuse(f"{key} must be a mapping with an integer {inner}")
    topics = info.get("topics_with_message_count")
    if not isinstance(topics, list):
        raise refuse("topics_with_message_count must be a list")
    for index, entry in enumerate(topics):
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not (
            isinstance(meta, dict)
            and all(isinstance(meta.get(k), str) for k in ("name", "type", "serialization_format"))
            and _is_count(entry.get("message_count"))
            and isinstance(meta.get("offered_qos_profiles", ""), (str, list))
            and isinstance(meta.get("type_description_hash", ""), str)
        ):
            raise refuse(
                f"topics_with_message_count[{index}] must hold topic_metadata (name, type, "
                "serialization_format: strings) and a message_count"
            )
    entries = info.get("files", [])
    if not isinstance(entries, list) or not all(
        isinstance(e, dict)
        and isinstance(e.get("path"), str)
        and _is_count(e.get("message_count", 0))
        and all(
            isinstance(e.get(key, {inner: 0}), dict)
            and isinstance(e.get(key, {inner: 0}).get(inner), int)
            for key, inner in (
                ("duration", "nanoseconds"),
                ("starting_time", "nanoseconds_since_epoch"),
            )
        )
        for e in entries
    ):
        raise refuse("files must be a list of mappings (path, message_count, times)")
    for key in ("compression_format", "compression_mode"):
        if not isinstance(info.get(key, ""), (str, type(None))):
            raise refuse(f"{key} must be a string")
    return info


def read_bag_metadata(bag: Path) -> dict[str, Any]:
    """The checked metadata of the bag directory ``bag``: metadata.yaml read as a regular file of
    at most :data:`MAX_BAG_METADATA_BYTES` (non-blocking open, bounded YAML:
    :mod:`modquad_common.bounded_reader`), then :func:`check_bag_metadata`. Raises
    :class:`BagError` in one line for a missing, non-regular, oversized, non-YAML or damaged one.
    """
    path = bag / METADATA_FILE
    if not os.path.lexists(path):
        raise BagError(f"{display_path(bag)}: not a rosbag2 bag (no {METADATA_FILE})")
    shown = display_path(path)
    text = read_text(path, _MetadataError, MAX_BAG_METADATA_BYTES)
    document = load_yaml(text, shown, _MetadataError)
    return check_bag_metadata(document, bag)


class _MetadataError(BagError):
    """metadata.yaml cannot be read or parsed (a :class:`BagError`)."""

    def __init__(self, message: str) -> None:
        suffix = "" if RECOVER_HINT in message else f"; {RECOVER_HINT}"
        super().__init__(message + suffix)


def bag_files(bag: Path) -> list[Path]:
    """The storage files of a bag: the path itself for one .mcap / .db3 file, else the files its
    metadata.yaml lists (checked: :func:`read_bag_metadata`); each one a regular file.
    """
    if bag.is_dir():
        info = read_bag_metadata(bag)
        files = [bag / PurePath(name).name for name in info["relative_file_paths"]]
    elif bag.suffix in (".mcap", ".db3"):
        files = [bag]
    else:
        raise BagError(
            f"{display_path(bag)}: not a rosbag2 bag (expected a bag directory, .mcap or .db3)"
        )
    for file in files:
        if not os.path.lexists(file):
            raise BagError(f"{display_path(file)}: listed in the bag but missing; {RECOVER_HINT}")
        check_regular_file(file)
    return files


@contextmanager
def open_bag(path: str | os.PathLike) -> Iterator[AnyReader]:
    """An open rosbags AnyReader of the rosbag2 bag at ``path`` (a bag directory or one .mcap /
    .db3 file); raises :class:`BagError` in one line when it is missing or not a readable bag.
    Nothing is handed to rosbags before :func:`bag_files` has checked the metadata (bounded,
    non-blocking) and that every storage file is a regular file.
    """
    bag = Path(path)
    if not os.path.lexists(bag):
        raise BagError(f"{display_path(bag)}: no such file or directory")
    bag_files(bag)
    try:
        reader = AnyReader([bag])
        reader.open()
    except BagError:
        raise
    except Exception as error:  # rosbags raises several kinds for corrupt files
        raise BagError(f"{bag}: cannot open bag: {_describe(error)}") from None
    try:
        yield reader
    finally:
        try:
            reader.close()
        except Exception:  # closing a half-read corrupt file must not mask the first error
            pass


def _describe(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


#: First fields that put a stamp (int32 sec, uint32 nanosec) at the start of the CDR payload.
_STAMP_FIELDS = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def _is_stamped(reader: AnyReader, msgtype: str) -> bool:
    """Whether messages of ``msgtype`` begin with a Header or a Time (e.g. rosgraph_msgs/Clock)."""
    definition = reader.typestore.fielddefs.get(msgtype)
    if not definition or not definition[1]:
        return False
    _, (node, detail) = definition[1][0]
    return node == Nodetype.NAME and detail in _STAMP_FIELDS


def cdr_stamp_ns(raw: bytes) -> int:
    """The leading stamp of a serialised stamped message, ns: after the 4-byte encapsulation
    header (byte 1: 1 little-endian, 0 big-endian) come int32 sec and uint32 nanosec.
    """
    order: Literal["little", "big"] = "little" if raw[1] == 1 else "big"
    sec = int.from_bytes(raw[4:8], order, signed=True)
    return sec * NS_PER_S + int.from_bytes(raw[8:12], order)


def bag_summary(reader: AnyReader, path: str | os.PathLike) -> BagSummary:
    """Per-topic counts, receive and stamp rates and time spans (one pass over the raw
    messages; stamps read from the CDR bytes, nothing else decoded).
    """
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    stamp_span: dict[str, tuple[int, int]] = {}
    try:
        stamped = {c.topic: _is_stamped(reader, c.msgtype) for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            topic = connection.topic
            first.setdefault(topic, timestamp)
            last[topic] = timestamp
            counts[topic] = counts.get(topic, 0) + 1
            if stamped[topic] and len(raw) >= 12:
                stamp = cdr_stamp_ns(raw)
                low, high = stamp_span.get(topic, (stamp, stamp))
                stamp_span[topic] = (min(low, stamp), max(high, stamp))
        connections = {c.topic: c.msgtype for c in reader.connections}
    except Exception as error:
        raise BagError(f"{path}: corrupt bag: {_describe(error)}") from None
    topics = []
    for name in sorted(connections):
        count = counts.get(name, 0)
        t0, t1 = first.get(name, 0), last.get(name, 0)
        duration = (t1 - t0) / NS_PER_S
        low, high = stamp_span.get(name, (0, 0))
        stamp_duration = (high - low) / NS_PER_S
        topics.append(
            TopicSummary(
                name,
                connections[name],
                count,
                t0,
                t1,
                duration,
                receive_rate=(count - 1) / duration if duration > 0 else 0.0,
                stamped=stamped.get(name, False),
                stamp_duration=stamp_duration,
                stamp_rate=(count - 1) / stamp_duration if stamp_duration > 0 else 0.0,
            )
        )
    start = min(first.values(), default=0)
    end = max(last.values(), default=0)
    return BagSummary(
        Path(path),
        _storage(path),
        start,
        end,
        (end - start) / NS_PER_S,
        sum(counts.values()),
        tuple(topics),
    )


def _storage(path: str | os.PathLike) -> str:
    bag = Path(path)
    files = [bag] if bag.is_file() else sorted(bag.iterdir())
    suffixes = {f.suffix for f in files if f.suffix in (".mcap", ".db3")}
    return ",".join(sorted({".mcap": "mcap", ".db3": "sqlite3"}[s] for s in suffixes))


def read_topic(reader: AnyReader, topic: str) -> list[tuple[int, DecodedMessage]]:
    """(receive time ns, decoded message) of every message on ``topic``, in receive order
    (empty when the bag has no such topic).
    """
    connections = [c for c in reader.connections if c.topic == topic]
    if not connections:
        return []
    try:
        return [
            (t, reader.deserialize(raw, c.msgtype))
            for c, t, raw in reader.messages(connections=connections)
        ]
    except Exception as error:
        raise BagError(f"corrupt messages on {topic}: {_describe(error)}") from None


# ---------------------------------------------------------------------------------- arrays
@dataclass(frozen=True)
class PoseSeries:
    """Poses sorted by stamp: stamps (N,) int ns; positions (N, 3) m, world; quaternions (N, 4)
    (x, y, z, w) body -> world; velocities (N, 3) m/s (Odometry: in the child frame;
    reference: world).
    """

    stamps: IntArray
    positions: FloatArray
    quaternions: FloatArray
    velocities: FloatArray

    @property
    def size(self) -> int:
        return int(self.stamps.size)


def _pose_series(stamps: list[int], rows: list[list[float]]) -> PoseSeries:
    t = np.asarray(stamps, dtype=np.int64)
    data = np.asarray(rows, dtype=np.float64).reshape(-1, 10)
    order = np.argsort(t, kind="stable")
    t, data = t[order], data[order]
    return PoseSeries(t, data[:, 0:3], data[:, 3:7], data[:, 7:10])


def odometry_series(messages: Sequence[tuple[int, DecodedMessage]]) -> PoseSeries:
    """Poses of nav_msgs/Odometry messages, by header stamp."""
    stamps, rows = [], []
    for _, msg in messages:
        p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        stamps.append(stamp_ns(msg.header.stamp))
        rows.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z])
    return _pose_series(stamps, rows)


def reference_series(messages: Sequence[tuple[int, DecodedMessage]]) -> tuple[PoseSeries, int]:
    """Setpoints of trajectory_msgs/MultiDOFJointTrajectory messages (DESIGN.md: one point, the
    current setpoint) and the number of messages skipped for having no point / transform.

    The setpoint's time is header.stamp + points[0].time_from_start; its pose is
    points[0].transforms[0] and its velocity points[0].velocities[0].linear (zeros if absent).
    """
    stamps, rows, skipped = [], [], 0
    for _, msg in messages:
        if not msg.points or not msg.points[0].transforms:
            skipped += 1
            continue
        point = msg.points[0]
        t, r = point.transforms[0].translation, point.transforms[0].rotation
        v = point.velocities[0].linear if point.velocities else None
        stamps.append(stamp_ns(msg.header.stamp) + duration_ns(point.time_from_start))
        rows.append(
            [
                t.x,
                t.y,
                t.z,
                r.x,
                r.y,
                r.z,
                r.w,
                *((v.x, v.y, v.z) if v is not None else (0.0, 0.0, 0.0)),
            ]
        )
    return _pose_series(stamps, rows), skipped


@dataclass(frozen=True)
class ActuatorSegment:
    """Consecutive /module_states samples (modquad_msgs/ModuleStateArray, or the
    ModuleCommandArray of older bags) of one structure, sorted by stamp:
    stamps (N,) int ns; tilt, twist (N, n) rad; thrust (N, n) N.
    """

    structure_id: str
    stamps: IntArray
    tilt: FloatArray
    twist: FloatArray
    thrust: FloatArray


def actuator_segments(messages: Sequence[tuple[int, DecodedMessage]]) -> list[ActuatorSegment]:
    """ModuleStateArray (or ModuleCommandArray) messages split into runs of one structure_id and
    module count (a
    structure change starts a new segment); messages with unequal array lengths are skipped.
    """
    segments: list[ActuatorSegment] = []
    current: tuple[str, int] | None = None
    stamps: list[int] = []
    rows: list[list[list[float]]] = []

    def flush() -> None:
        if current is not None and stamps:
            t = np.asarray(stamps, dtype=np.int64)
            data = np.asarray(rows, dtype=np.float64).reshape(len(stamps), 3, current[1])
            order = np.argsort(t, kind="stable")
            t, data = t[order], data[order]
            segments.append(ActuatorSegment(current[0], t, data[:, 0], data[:, 1], data[:, 2]))

    for _, msg in messages:
        n = len(msg.thrust)
        if len(msg.tilt) != n or len(msg.twist) != n:
            continue
        key = (str(msg.structure_id), n)
        if key != current:
            flush()
            current, stamps, rows = key, [], []
        stamps.append(stamp_ns(msg.header.stamp))
        rows.append([list(msg.tilt), list(msg.twist), list(msg.thrust)])
    flush()
    return segments


@dataclass(frozen=True)
class StructureInfo:
    """The fields of a modquad_msgs/FlightStructure message the inspector reports.

    max_thrusts (n,) N in structure order; fitness dimensionless (-inf under-actuated);
    hover_thrust_margin N; total_mass kg; received_ns the bag receive time.
    """

    structure_id: str
    n: int
    module_ids: tuple[str, ...]
    max_thrusts: FloatArray
    total_mass: float
    fitness: float
    condition_number: float
    over_actuated: bool
    hover_thrust_margin: float
    method: str
    seed: int
    received_ns: int


def structures(messages: Sequence[tuple[int, DecodedMessage]]) -> list[StructureInfo]:
    """FlightStructure messages in receive order, one entry per structure_id (the first)."""
    seen: dict[str, StructureInfo] = {}
    for received, msg in messages:
        if msg.structure_id in seen:
            continue
        seen[msg.structure_id] = StructureInfo(
            structure_id=str(msg.structure_id),
            n=len(msg.modules),
            module_ids=tuple(str(m.id) for m in msg.modules),
            max_thrusts=np.array([m.max_thrust for m in msg.modules], dtype=np.float64),
            total_mass=float(sum(m.mass for m in msg.modules)),
            fitness=float(msg.fitness),
            condition_number=float(msg.condition_number),
            over_actuated=bool(msg.over_actuated),
            hover_thrust_margin=float(msg.hover_thrust_margin),
            method=str(msg.method),
            seed=int(msg.seed),
            received_ns=int(received),
        )
    return list(seen.values())


__all__ = [
    "ActuatorSegment",
    "BagError",
    "BagSummary",
    "MessageTypes",
    "PoseSeries",
    "StructureInfo",
    "TopicSummary",
    "actuator_segments",
    "bag_summary",
    "find_msg_file",
    "odometry_series",
    "open_bag",
    "read_topic",
    "reference_series",
    "structures",
]
