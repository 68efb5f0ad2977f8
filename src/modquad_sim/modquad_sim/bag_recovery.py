"""Recovery of a rosbag2 MCAP bag: a writer that died before closing it, a damaged MCAP, a
missing or damaged metadata.yaml.

A killed writer leaves the MCAP magic and header followed by complete records and, possibly, a
torn last record; the summary, footer and end magic are missing, so seeking readers (rosbags
included) refuse it, and metadata.yaml may be missing or stale. Damage (a flipped byte, a
clobbered block) can hit any record. :func:`scan_mcap` walks the records from the start:

* a chunk whose CRC-32 (written by :mod:`.bag_durability`'s writer) does not match its records,
  or whose records do not parse, is **corrupt**: it is dropped and counted, the scan goes on with
  the next record;
* in a chunk without CRC (other writers), a message whose log time lies outside the chunk's own
  time range is corrupt and dropped alone;
* where the record framing itself is lost (a length that runs past the file, an unknown opcode)
  the scan looks for the next intact chunk (a consistent header and, in a file with CRCs, a
  matching CRC) and counts the bytes skipped; what no intact chunk follows is the torn tail.

:func:`recover_bag` then makes the bag readable with every intact record: a file that is only
unclosed (nothing corrupt, log times in order) is truncated to its last complete record and
closed (DataEnd, a footer without summary section and the end magic: a valid MCAP that readers
scan linearly, as the MCAP specification allows); any other damaged or out-of-order file is
rewritten, indexed, from its intact records (the original is kept beside it as
``<name>.mcap.damaged`` when recovering in place). metadata.yaml is always rebuilt from what the
MCAP holds, as ``ros2 bag reindex`` does, whatever the old one holds (its type hashes are kept
when it can be read). In place (``output=None``) or into a copy (the bag is then left as it is).

Every file is opened non-blocking and must be a regular file (:func:`~.bag_io.open_regular_file`):
a FIFO or a device named like a bag file is refused, never waited on.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
import mmap
import os
from pathlib import Path
import shutil
import struct
import tempfile
import zlib

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.storage_mcap import decompress, get_qos
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from modquad_common.bounded_reader import display_path

from .bag_durability import DEFAULT_CHUNK_BYTES, DurableWriter, metadata_document, write_metadata
from .bag_io import BagError, METADATA_FILE, open_regular_file, read_bag_metadata

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x0F,
)
#: Opcodes the MCAP specification defines (0x01 .. 0x0F); anything else is not a record.
KNOWN_OPCODES = frozenset(range(0x01, 0x10))
RECORD_PREFIX = 9  # opcode (1 byte) + content length (uint64)
FOOTER_BYTES = RECORD_PREFIX + 20 + len(MAGIC)  # footer record + end magic
#: Largest record accepted while scanning, bytes (a chunk is at most a few MiB; a larger
#: length is a torn or corrupt length field, not a record).
MAX_RECORD_BYTES = 1 << 30
#: Chunk compressions readers know (rosbags: none, zstd, lz4).
CHUNK_COMPRESSIONS = ("", "zstd", "lz4")
#: Suffix of the original MCAP kept beside a rewritten one (in-place recovery).
DAMAGED_SUFFIX = ".damaged"
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, crc
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
#: Bytes of a chunk record's content before its compression name.
_CHUNK_FIXED = _CHUNK_HEAD.size + 4


@dataclass(frozen=True)
class Schema:
    """An MCAP schema record: id, name (the message type), encoding, data (the definition)."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    """An MCAP channel record: id, schema id, topic, message encoding, metadata (the serialised
    key -> value map, where rosbag2 keeps the offered QoS profiles).
    """

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: bytes


@dataclass
class McapScan:
    """What an MCAP file holds, from a linear scan of its records.

    Attributes
    ----------
    path : the file.
    size : file size, bytes.
    closed : True when the file ends with a footer and the end magic.
    data_end : end offset of the last complete data record, bytes.
    chunks, messages : intact chunks and the intact messages (in chunks and outside them).
    counts : channel id -> intact messages.
    topics : channel id -> topic name.
    first_ns, last_ns : smallest / largest intact message log (receive) time, ns (0 without).
    corrupt_chunks : chunks dropped (CRC mismatch, undecodable, records that do not parse).
    corrupt_chunk_messages : messages in the corrupt chunks, where their records still parse.
    bad_messages : messages dropped alone (a log time outside their chunk's time range).
    skipped_bytes : bytes skipped where the record framing was lost, before an intact chunk.
    ordered : whether the intact messages' log times never decrease in file order.
    crc_chunks : intact chunks whose CRC was checked (0 in files written without CRCs).
    """

    path: Path
    size: int
    closed: bool
    data_end: int = 0
    chunks: int = 0
    messages: int = 0
    counts: dict[int, int] = field(default_factory=dict)
    topics: dict[int, str] = field(default_factory=dict)
    first_ns: int = 0
    last_ns: int = 0
    corrupt_chunks: int = 0
    corrupt_chunk_messages: int = 0
    bad_messages: int = 0
    skipped_bytes: int = 0
    ordered: bool = True
    crc_chunks: int = 0
    schemas: dict[int, Schema] = field(default_factory=dict, repr=False)
    channels: dict[int, Channel] = field(default_factory=dict, repr=False)
    #: (offset, length) of every intact data record (chunk or top-level message), file order.
    intact: list[tuple[int, int]] = field(default_factory=list, repr=False)

    @property
    def dropped_bytes(self) -> int:
        """Bytes after the last complete record (the torn tail) of an unclosed file."""
        return 0 if self.closed else self.size - self.data_end

    @property
    def damaged(self) -> bool:
        """Whether anything but a torn tail was dropped (corrupt chunks or messages, gaps)."""
        return bool(self.corrupt_chunks or self.bad_messages or self.skipped_bytes)

    def _message(self, channel: int, log_ns: int) -> None:
        if self.messages and log_ns < self.last_ns:
            self.ordered = False
        self.counts[channel] = self.counts.get(channel, 0) + 1
        self.first_ns = log_ns if not self.messages else min(self.first_ns, log_ns)
        self.last_ns = max(self.last_ns, log_ns)
        self.messages += 1


# ---------------------------------------------------------------------------------- reading
def _string(data: bytes | mmap.mmap, offset: int, end: int) -> tuple[str, int]:
    """An MCAP string (uint32 length + UTF-8) at ``offset``; (text, offset after it)."""
    (length,) = _U32.unpack_from(data, offset)
    stop = offset + 4 + length
    if stop > end:
        raise ValueError("string past its record")
    return bytes(data[offset + 4 : stop]).decode(), stop


def _schema(data: bytes, start: int, end: int) -> Schema:
    (schema_id,) = _U16.unpack_from(data, start)
    name, offset = _string(data, start + 2, end)
    encoding, offset = _string(data, offset, end)
    (length,) = _U32.unpack_from(data, offset)
    if offset + 4 + length > end:
        raise ValueError("schema data past its record")
    return Schema(schema_id, name, encoding, bytes(data[offset + 4 : offset + 4 + length]))


def _channel(data: bytes, start: int, end: int) -> Channel:
    channel_id, schema_id = struct.unpack_from("<HH", data, start)
    topic, offset = _string(data, start + 4, end)
    encoding, offset = _string(data, offset, end)
    (map_length,) = _U32.unpack_from(data, offset)
    offset += 4
    stop = offset + map_length
    if stop > end:
        raise ValueError("channel metadata past its record")
    position = offset
    while position < stop:  # the map must parse: key, value, key, value ...
        _, position = _string(data, position, stop)
        _, position = _string(data, position, stop)
    return Channel(channel_id, schema_id, topic, encoding, bytes(data[offset:stop]))


@dataclass
class _Records:
    """The records of one chunk (or of one top-level record), parsed but not yet trusted."""

    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    #: (channel id, log time ns, start, end of the payload) per message
    messages: list[tuple[int, int, int, int]] = field(default_factory=list)


def _parse_records(data: bytes, known_channels: set[int]) -> _Records:
    """Every record of ``data`` (a chunk's decompressed content); raises ValueError /
    struct.error on one that does not parse or a message of an unknown channel.
    """
    records = _Records()
    channels = set(known_channels)
    position = 0
    while position < len(data):
        if position + RECORD_PREFIX > len(data):
            raise ValueError("record header past the chunk end")
        op = data[position]
        (length,) = _U64.unpack_from(data, position + 1)
        start, position = position + RECORD_PREFIX, position + RECORD_PREFIX + length
        if position > len(data) or op not in KNOWN_OPCODES:
            raise ValueError("record past the chunk end or unknown")
        if op == OP_MESSAGE:
            channel, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(data, start)
            if channel not in channels:
                raise ValueError("message of an unknown channel")
            records.messages.append((channel, log_ns, start + _MESSAGE_HEAD.size, position))
        elif op == OP_CHANNEL:
            channel_record = _channel(data, start, position)
            channels.add(channel_record.id)
            records.channels.append(channel_record)
        elif op == OP_SCHEMA:
            records.schemas.append(_schema(data, start, position))
    return records


@dataclass(frozen=True)
class _Chunk:
    start_ns: int
    end_ns: int
    crc: int
    content: bytes


def _chunk(data: bytes | mmap.mmap, offset: int, length: int, check_crc: bool) -> _Chunk:
    """The decompressed content of the chunk record at ``offset`` (content ``length`` bytes);
    raises ValueError for an inconsistent header, an undecodable body or a CRC mismatch.
    """
    start = offset + RECORD_PREFIX
    end = start + length
    if length < _CHUNK_FIXED + 8:
        raise ValueError("chunk record too short")
    start_ns, end_ns, uncompressed_size, crc = _CHUNK_HEAD.unpack_from(data, start)
    compression, body = _string(data, start + _CHUNK_HEAD.size, end)
    if compression not in CHUNK_COMPRESSIONS or start_ns > end_ns:
        raise ValueError("inconsistent chunk header")
    (compressed_size,) = _U64.unpack_from(data, body)
    if body + 8 + compressed_size != end or uncompressed_size > MAX_RECORD_BYTES:
        raise ValueError("chunk sizes do not match its record")
    compressed = bytes(data[body + 8 : end])
    try:
        content = decompress(compressed, compression, uncompressed_size, 0)
    except Exception as error:  # rosbags' ReaderError, zstd/lz4 errors: not decodable
        raise ValueError(f"chunk not decodable: {error}") from None
    if check_crc and crc and zlib.crc32(content) != crc:
        raise ValueError("chunk CRC mismatch")
    return _Chunk(start_ns, end_ns, crc, content)


def _plausible_chunk(data: mmap.mmap, offset: int, size: int, crc_required: bool) -> int | None:
    """The content length of an intact chunk record starting at ``offset`` (None if there is
    none): consistent header, decodable, CRC matching (required when the file has CRCs).
    """
    if offset + RECORD_PREFIX + _CHUNK_FIXED + 8 > size:
        return None
    (length,) = _U64.unpack_from(data, offset + 1)
    if length > MAX_RECORD_BYTES or offset + RECORD_PREFIX + length > size:
        return None
    (crc,) = _U32.unpack_from(data, offset + RECORD_PREFIX + _CHUNK_HEAD.size - 4)
    if crc_required and not crc:
        return None
    try:
        _chunk(data, offset, length, check_crc=True)
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
    return length


def _resync(data: mmap.mmap, start: int, size: int, crc_required: bool) -> int | None:
    """Offset of the next intact chunk record at or after ``start`` (None: none)."""
    position = data.find(bytes([OP_CHUNK]), start)
    while position != -1:
        if _plausible_chunk(data, position, size, crc_required) is not None:
            return position
        position = data.find(bytes([OP_CHUNK]), position + 1)
    return None


def mcap_is_closed(path: Path) -> bool:
    """True when ``path`` ends with an MCAP footer record and the end magic (refused with
    :class:`~.bag_io.BagError` when it is not a regular file).
    """
    descriptor = open_regular_file(path)
    try:
        size = os.fstat(descriptor).st_size
        if size < len(MAGIC) + FOOTER_BYTES:
            return False
        tail = os.pread(descriptor, FOOTER_BYTES, size - FOOTER_BYTES)
    finally:
        os.close(descriptor)
    return tail[0] == OP_FOOTER and tail[-len(MAGIC) :] == MAGIC


def _scan_chunk(data: mmap.mmap, offset: int, length: int, scan: McapScan) -> None:
    """Add the chunk at ``offset`` to ``scan``: intact, or corrupt (counted, dropped)."""
    try:
        chunk = _chunk(data, offset, length, check_crc=True)
        records = _parse_records(chunk.content, set(scan.channels))
    except (ValueError, struct.error, UnicodeDecodeError):
        scan.corrupt_chunks += 1
        try:  # how many messages it held, if its records still parse without the CRC
            chunk = _chunk(data, offset, length, check_crc=False)
            parsed = _parse_records(chunk.content, set(scan.channels))
            scan.corrupt_chunk_messages += len(parsed.messages)
        except (ValueError, struct.error, UnicodeDecodeError):
            pass
        return
    scan.chunks += 1
    scan.crc_chunks += bool(chunk.crc)
    for schema in records.schemas:
        scan.schemas.setdefault(schema.id, schema)
    for channel in records.channels:
        scan.channels.setdefault(channel.id, channel)
        scan.topics[channel.id] = channel.topic
    for channel_id, log_ns, _, _ in records.messages:
        if not chunk.crc and not chunk.start_ns <= log_ns <= chunk.end_ns:
            scan.bad_messages += 1  # no CRC to tell: its own time contradicts its chunk
            continue
        scan._message(channel_id, log_ns)
    scan.intact.append((offset, length))


def _scan_top_level(data: mmap.mmap, op: int, offset: int, length: int, scan: McapScan) -> None:
    """Add a record outside chunks (schema, channel, message) to ``scan``."""
    content = bytes(data[offset : offset + RECORD_PREFIX + length])
    try:
        records = _parse_records(content, set(scan.channels))
    except (ValueError, struct.error, UnicodeDecodeError):
        scan.bad_messages += op == OP_MESSAGE
        return
    for schema in records.schemas:
        scan.schemas.setdefault(schema.id, schema)
    for channel in records.channels:
        scan.channels.setdefault(channel.id, channel)
        scan.topics[channel.id] = channel.topic
    for channel_id, log_ns, _, _ in records.messages:
        scan._message(channel_id, log_ns)
    if records.messages:
        scan.intact.append((offset, length))


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """Scan an MCAP file's data records up to its DataEnd / footer or its end (see the module
    docstring: corrupt chunks and messages are counted and dropped, lost framing is re-found at
    the next intact chunk).

    Raises :class:`BagError` when it is not a regular file or not an MCAP file (bad magic or
    header). Memory: the file is mapped, one chunk is decoded at a time.
    """
    path = Path(path)
    descriptor = open_regular_file(path)
    try:
        size = os.fstat(descriptor).st_size
        if size < len(MAGIC) + RECORD_PREFIX:
            raise BagError(f"{display_path(path)}: not an MCAP file (too short)")
        with mmap.mmap(descriptor, 0, access=mmap.ACCESS_READ) as data:
            return _scan(data, path, size)
    finally:
        os.close(descriptor)


def _scan(data: mmap.mmap, path: Path, size: int) -> McapScan:
    shown = display_path(path)
    closed = (
        size >= len(MAGIC) + FOOTER_BYTES
        and data[size - FOOTER_BYTES] == OP_FOOTER
        and data[size - len(MAGIC) :] == MAGIC
    )
    scan = McapScan(path, size, closed)
    if data[: len(MAGIC)] != MAGIC:
        raise BagError(f"{shown}: not an MCAP file (bad magic)")
    if data[len(MAGIC)] != OP_HEADER:
        raise BagError(f"{shown}: not an MCAP file (no header record)")
    (header_length,) = _U64.unpack_from(data, len(MAGIC) + 1)
    position = len(MAGIC) + RECORD_PREFIX + header_length
    if position > size:
        raise BagError(f"{shown}: not an MCAP file (torn header record)")
    scan.data_end = position
    while position + RECORD_PREFIX <= size:
        op = data[position]
        (length,) = _U64.unpack_from(data, position + 1)
        end = position + RECORD_PREFIX + length
        if op in (OP_DATA_END, OP_FOOTER):
            break  # the end of the data section (the summary follows)
        if op not in KNOWN_OPCODES or length > MAX_RECORD_BYTES or end > size:
            # The framing is lost here: a torn tail, or a damaged length / opcode.
            found = _resync(data, position + 1, size, crc_required=scan.crc_chunks > 0)
            if found is None:
                break
            scan.skipped_bytes += found - position
            position = found
            continue
        if op == OP_CHUNK:
            _scan_chunk(data, position, length, scan)
        elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
            _scan_top_level(data, op, position, length, scan)
        position = scan.data_end = end
    return scan


def _intact_messages(data: mmap.mmap, scan: McapScan) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time ns, payload) of every intact message, in file order."""
    for offset, length in scan.intact:
        time_range: tuple[int, int] | None = None  # checked in chunks without CRC
        if data[offset] == OP_CHUNK:
            chunk = _chunk(data, offset, length, check_crc=True)
            content = chunk.content
            if not chunk.crc:
                time_range = (chunk.start_ns, chunk.end_ns)
        else:
            content = bytes(data[offset : offset + RECORD_PREFIX + length])
        for channel_id, log_ns, start, end in _parse_records(content, set(scan.channels)).messages:
            if time_range is not None and not time_range[0] <= log_ns <= time_range[1]:
                continue
            yield channel_id, log_ns, content[start:end]


# ---------------------------------------------------------------------------------- writing
def close_mcap(source: Path, scan: McapScan, target: Path | None = None) -> None:
    """Make an unclosed MCAP valid: its first ``scan.data_end`` bytes, then DataEnd, a footer
    without summary section and the end magic; written to ``target`` (a copy), else in place.
    """
    ending = bytes([OP_DATA_END]) + _U64.pack(4) + _U32.pack(0)
    ending += (
        bytes([OP_FOOTER]) + _U64.pack(20) + _U64.pack(0) + _U64.pack(0) + _U32.pack(0) + MAGIC
    )
    if target is None:
        with open(source, "r+b") as stream:
            stream.truncate(scan.data_end)
            stream.seek(scan.data_end)
            stream.write(ending)
            stream.flush()
            os.fsync(stream.fileno())
        return
    with open(source, "rb") as inp, open(target, "xb") as out:
        remaining = scan.data_end
        while remaining:
            block = inp.read(min(remaining, 1 << 20))
            if not block:
                raise BagError(f"{source}: shrank while being recovered")
            out.write(block)
            remaining -= len(block)
        out.write(ending)
        out.flush()
        os.fsync(out.fileno())


def _schema_hash(msgtype: str, definition: str) -> str:
    """The RIHS01 hash of ``msgtype`` from its (concatenated) definition; '' when unknown."""
    try:
        typestore = get_typestore(Stores.EMPTY)
        typestore.register(get_types_from_msg(definition, msgtype))
        return typestore.hash_rihs01(msgtype)
    except Exception:  # a definition rosbags cannot parse: the hash stays unknown
        return ""


#: Placeholder hash for rosbags' writer (it stores none in the MCAP; metadata is rebuilt apart).
_PLACEHOLDER_HASH = "RIHS01_" + "0" * 64


def rewrite_mcap(source: Path, scan: McapScan, target: Path) -> None:
    """Write ``target`` (a new file), an indexed MCAP with every intact message of ``source``
    (chunks with CRCs, a summary, a footer), through :class:`~.bag_durability.DurableWriter`.
    """
    with tempfile.TemporaryDirectory(prefix=".recover-", dir=target.parent) as scratch:
        bag = Path(scratch) / "bag"
        writer = DurableWriter(bag, chunk_bytes=DEFAULT_CHUNK_BYTES)
        writer.open()
        connections: dict[int, Connection] = {}
        descriptor = open_regular_file(source)
        try:
            with mmap.mmap(descriptor, 0, access=mmap.ACCESS_READ) as data:
                for channel_id, log_ns, payload in _intact_messages(data, scan):
                    connection = connections.get(channel_id)
                    if connection is None:
                        connection = connections[channel_id] = _add_connection(
                            writer, scan, channel_id
                        )
                    writer.write(connection, log_ns, payload)
        finally:
            os.close(descriptor)
        writer.close()
        os.replace(bag / "bag.mcap", target)


def _add_connection(writer: DurableWriter, scan: McapScan, channel_id: int) -> Connection:
    channel = scan.channels[channel_id]
    schema = scan.schemas.get(channel.schema_id)
    msgtype = schema.name if schema is not None else "unknown/msg/Unknown"
    definition = schema.data.decode(errors="replace") if schema is not None else ""
    return writer.add_connection(
        channel.topic,
        msgtype,
        msgdef=definition,
        rihs01=_PLACEHOLDER_HASH,
        serialization_format=channel.message_encoding,
        offered_qos_profiles=_qos(channel),
    )


def _qos(channel: Channel) -> list:
    try:
        return list(get_qos(channel.metadata))
    except Exception:  # unparsable QoS metadata: the topic keeps no QoS profile
        return []


# ---------------------------------------------------------------------------------- bags
@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    bag : the readable bag (the input, or the copy).
    repaired : MCAP files that had to be closed or rewritten (empty: the MCAP was intact).
    messages : messages in the recovered bag.
    first_ns, last_ns : receive times of the first / last message recovered, ns.
    dropped_bytes : bytes of torn tails discarded.
    listed_before : message_count of the metadata.yaml found (None: none or unreadable), i.e.
        what the recorder had synced when it last rewrote it.
    topic_counts : topic -> messages recovered.
    corrupt_chunks, corrupt_chunk_messages : chunks dropped as corrupt, and the messages they
        held (where their records still parse).
    bad_messages : messages dropped alone (a log time outside their chunk's time range).
    skipped_bytes : unreadable bytes skipped between intact records.
    rewritten : whether the MCAP was rewritten (indexed) rather than only closed.
    kept_original : the damaged original kept beside a rewritten MCAP (in-place only).
    metadata_rebuilt : whether metadata.yaml was (re)written from the MCAP.
    """

    bag: Path
    repaired: tuple[str, ...]
    messages: int
    first_ns: int
    last_ns: int
    dropped_bytes: int
    listed_before: int | None
    topic_counts: dict[str, int]
    corrupt_chunks: int = 0
    corrupt_chunk_messages: int = 0
    bad_messages: int = 0
    skipped_bytes: int = 0
    rewritten: bool = False
    kept_original: Path | None = None
    metadata_rebuilt: bool = False

    def describe(self) -> str:
        """One line for a report."""
        rebuilt = "; metadata.yaml rebuilt from the MCAP" if self.metadata_rebuilt else ""
        if not self.repaired:
            return f"bag closed cleanly: {self.messages} messages, MCAP intact{rebuilt}"
        span = (self.last_ns - self.first_ns) * 1e-9 if self.messages else 0.0
        parts = [
            f"recovered {self.messages} messages over {span:.3f} s from {', '.join(self.repaired)}"
        ]
        if self.dropped_bytes:
            parts.append(f"dropped a torn tail of {self.dropped_bytes} bytes")
        if self.corrupt_chunks:
            parts.append(
                f"dropped {self.corrupt_chunks} corrupt chunk(s) holding "
                f"{self.corrupt_chunk_messages} message(s)"
            )
        if self.bad_messages:
            parts.append(
                f"dropped {self.bad_messages} message(s) with a log time outside their chunk"
            )
        if self.skipped_bytes:
            parts.append(f"skipped {self.skipped_bytes} unreadable bytes")
        if self.rewritten:
            kept = (
                f" (the original kept as {self.kept_original.name})" if self.kept_original else ""
            )
            parts.append(f"rewrote the MCAP from its intact records, indexed{kept}")
        if self.listed_before is not None:
            parts.append(f"its metadata.yaml listed {self.listed_before}")
        what = "bag was not closed (writer killed?)" if not self.rewritten else "bag was damaged"
        return f"{what}: " + "; ".join(parts) + rebuilt


def _old_metadata(bag: Path) -> dict | None:
    """The old metadata of ``bag`` if it reads and checks out (bounded), else None."""
    try:
        return read_bag_metadata(bag)
    except BagError:
        return None


def _mcap_files(bag: Path) -> list[Path]:
    """The regular ``*.mcap`` files of a bag directory (what metadata.yaml lists is not trusted:
    it may be damaged or point anywhere).
    """
    return sorted(f for f in bag.glob("*.mcap") if f.is_file() and not f.is_symlink()) or sorted(
        bag.glob("*.mcap")
    )


def _mcap_file(bag: Path) -> Path:
    files = _mcap_files(bag)
    if not files:
        raise BagError(
            f"{display_path(bag)}: not a rosbag2 bag (no metadata.yaml and no .mcap file)"
        )
    if len(files) > 1:
        raise BagError(
            f"{display_path(bag)}: {len(files)} MCAP files; recovery handles one-file bags "
            "(the recorder's)"
        )
    return files[0]


def needs_recovery(bag: str | os.PathLike) -> bool:
    """True when a bag directory (or .mcap file) has an unclosed MCAP file, or an MCAP file
    but no metadata.yaml (a damaged metadata.yaml is refused by :func:`~.bag_io.open_bag`
    instead, and repaired by ``--recover``).
    """
    bag = Path(bag)
    if not bag.is_dir():
        return bag.suffix == ".mcap" and not mcap_is_closed(bag)
    mcaps = _mcap_files(bag)
    if not mcaps:
        return False
    return not os.path.lexists(bag / METADATA_FILE) or not all(mcap_is_closed(f) for f in mcaps)


def _type_hashes(old: dict | None) -> dict[tuple[str, str], str]:
    hashes = {}
    for entry in (old or {}).get("topics_with_message_count") or []:
        meta = entry["topic_metadata"]  # checked by read_bag_metadata
        hashes[(meta["name"], meta["type"])] = str(meta.get("type_description_hash", ""))
    return hashes


def _repair(source: Path, scan: McapScan, target: Path | None) -> tuple[Path, Path | None]:
    """Close or rewrite ``source`` (see :func:`recover_bag`) into ``target`` or in place;
    returns (the readable MCAP, the kept damaged original or None).
    """
    if not scan.damaged and scan.ordered:
        close_mcap(source, scan, target)
        return (target or source), None
    if target is not None:
        rewrite_mcap(source, scan, target)
        return target, None
    kept = source.with_name(source.name + DAMAGED_SUFFIX)
    fresh = source.with_name(source.name + ".recovering")
    rewrite_mcap(source, scan, fresh)
    os.replace(source, kept)
    os.replace(fresh, source)
    return source, kept


def recover_bag(bag: str | os.PathLike, output: str | os.PathLike | None = None) -> Recovery:
    """Make a bag directory (or a lone .mcap file) readable with every intact record: close an
    unclosed MCAP, rewrite a damaged or out-of-order one (see the module docstring), and rebuild
    metadata.yaml from the MCAP whatever the old one holds; in place, or into ``output`` (a new
    directory; the bag is then not modified).

    Raises :class:`BagError` when the path is no (one-file) MCAP bag, not a regular file, or
    ``output`` exists.
    """
    bag = Path(bag)
    if not os.path.lexists(bag):
        raise BagError(f"{display_path(bag)}: no such file or directory")
    if output is not None and os.path.lexists(output):
        raise BagError(f"{display_path(Path(output))}: already exists, not overwriting it")
    single = not bag.is_dir()
    old = None if single else _old_metadata(bag)
    source = bag if single else _mcap_file(bag)
    scan = scan_mcap(source)
    target_dir = None if single else (bag if output is None else Path(output))
    if output is not None:
        Path(output).mkdir(parents=True)
    copy = None if output is None else Path(output) / source.name
    repaired: tuple[str, ...] = ()
    kept = None
    needs_work = not scan.closed or scan.damaged or not scan.ordered
    if needs_work:
        file, kept = _repair(source, scan, copy)
        repaired = (source.name,)
    else:
        file = source if copy is None else copy
        if copy is not None:
            shutil.copyfile(source, copy)
    try:
        reader = Reader(file)
        reader.open()
    except Exception as error:  # rosbags raises several kinds for corrupt files
        raise BagError(
            f"{display_path(file)}: unreadable after recovery: {type(error).__name__}: {error}"
        ) from None
    try:
        hashes = _type_hashes(old)
        connections = [
            c._replace(
                digest=hashes.get((c.topic, c.msgtype))
                or _schema_hash(c.msgtype, c.msgdef.data)
                or c.digest
            )
            for c in reader.connections
        ]
        counts = {c.id: c.msgcount for c in connections}
        total = sum(counts.values())
        first, last = (reader.start_time, reader.end_time - 1) if total else (0, 0)
    finally:
        reader.close()
    if target_dir is not None:
        write_metadata(target_dir, metadata_document(file.name, connections, counts, first, last))
    topic_counts: dict[str, int] = {}
    for c in connections:
        topic_counts[c.topic] = topic_counts.get(c.topic, 0) + counts[c.id]
    listed = old.get("message_count") if old is not None else None
    return Recovery(
        target_dir or file,
        repaired,
        total,
        first,
        last,
        scan.dropped_bytes,
        listed if isinstance(listed, int) else None,
        topic_counts,
        corrupt_chunks=scan.corrupt_chunks,
        corrupt_chunk_messages=scan.corrupt_chunk_messages,
        bad_messages=scan.bad_messages,
        skipped_bytes=scan.skipped_bytes,
        rewritten=needs_work and (scan.damaged or not scan.ordered),
        kept_original=kept,
        metadata_rebuilt=target_dir is not None,
    )


__all__ = [
    "DAMAGED_SUFFIX",
    "McapScan",
    "Recovery",
    "close_mcap",
    "mcap_is_closed",
    "needs_recovery",
    "recover_bag",
    "rewrite_mcap",
    "scan_mcap",
]
