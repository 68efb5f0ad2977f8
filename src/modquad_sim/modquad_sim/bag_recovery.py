"""Recovery of a rosbag2 MCAP bag whose writer died (SIGKILL, power loss) before closing it.

Such a file is the MCAP magic and header followed by complete records and, possibly, a torn
last record; the summary, footer and end magic are missing, so seeking readers (rosbags
included) refuse it, and metadata.yaml may be missing or stale. :func:`scan_mcap` walks the
records from the start and stops at the first incomplete or inconsistent one; everything before
it is intact. :func:`recover_bag` then closes each such file (truncated to its last complete
record, then a DataEnd record, a footer without summary section and the end magic: a valid MCAP
that readers scan linearly, as the MCAP specification allows) and rebuilds metadata.yaml from
what the file holds, as ``ros2 bag reindex`` does, keeping the type hashes of an existing
metadata.yaml. In place (``output=None``) or into a copy (the bag is then left untouched).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import struct

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.storage_mcap import decompress
import yaml

from .bag_durability import metadata_document, METADATA_NAME, write_metadata
from .bag_io import BagError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = (
    0x01,
    0x02,
    0x04,
    0x05,
    0x06,
    0x0F,
)
RECORD_PREFIX = 9  # opcode (1 byte) + content length (uint64)
FOOTER_BYTES = RECORD_PREFIX + 20 + len(MAGIC)  # footer record + end magic
#: Largest record accepted while scanning, bytes (a chunk is at most a few MiB; a larger
#: length is a torn or corrupt length field, not a record).
MAX_RECORD_BYTES = 1 << 30
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, crc
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


@dataclass
class McapScan:
    """What an MCAP file holds, from a linear scan of its records.

    Attributes
    ----------
    path : the file.
    size : file size, bytes.
    closed : True when the file ends with a footer and the end magic (nothing to recover).
    data_end : end offset of the last complete data record, bytes.
    chunks, messages : complete chunks and the messages in them (and outside chunks).
    counts : channel id -> messages.
    topics : channel id -> topic name.
    first_ns, last_ns : smallest / largest message log (receive) time, ns (0 without messages).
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

    @property
    def dropped_bytes(self) -> int:
        """Bytes after the last complete record (the torn tail) of an unclosed file."""
        return 0 if self.closed else self.size - self.data_end

    def _message(self, channel: int, log_ns: int) -> None:
        self.counts[channel] = self.counts.get(channel, 0) + 1
        self.first_ns = log_ns if not self.messages else min(self.first_ns, log_ns)
        self.last_ns = max(self.last_ns, log_ns)
        self.messages += 1


def mcap_is_closed(path: Path) -> bool:
    """True when ``path`` ends with an MCAP footer record and the end magic."""
    size = path.stat().st_size
    if size < len(MAGIC) + FOOTER_BYTES:
        return False
    with open(path, "rb") as stream:
        stream.seek(size - FOOTER_BYTES)
        tail = stream.read(FOOTER_BYTES)
    return tail[0] == OP_FOOTER and tail[-len(MAGIC) :] == MAGIC


def _scan_records(data: bytes, scan: McapScan) -> None:
    """Count the schema/channel/message records of a chunk's content (raises on a bad one)."""
    position = 0
    while position < len(data):
        if position + RECORD_PREFIX > len(data):
            raise ValueError("record header past the chunk end")
        op = data[position]
        (length,) = _U64.unpack_from(data, position + 1)
        start, position = position + RECORD_PREFIX, position + RECORD_PREFIX + length
        if position > len(data):
            raise ValueError("record past the chunk end")
        if op == OP_MESSAGE:
            channel, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(data, start)
            scan._message(channel, log_ns)
        elif op == OP_CHANNEL:
            (channel,) = _U16.unpack_from(data, start)
            (name_length,) = _U32.unpack_from(data, start + 4)
            scan.topics[channel] = data[start + 8 : start + 8 + name_length].decode()


def _chunk_content(record: bytes) -> bytes:
    """The decompressed records of a chunk record's content (raises on an inconsistent one)."""
    _, _, uncompressed_size, crc = _CHUNK_HEAD.unpack_from(record, 0)
    (name_length,) = _U32.unpack_from(record, _CHUNK_HEAD.size)
    offset = _CHUNK_HEAD.size + 4
    compression = record[offset : offset + name_length].decode()
    (compressed_size,) = _U64.unpack_from(record, offset + name_length)
    offset += name_length + 8
    if offset + compressed_size > len(record):
        raise ValueError("chunk data past the record end")
    return decompress(
        record[offset : offset + compressed_size], compression, uncompressed_size, crc
    )


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """Scan an MCAP file's records up to its footer or its first incomplete / corrupt record.

    Raises :class:`BagError` when it is not an MCAP file (bad magic or header). Memory: one
    record at a time.
    """
    path = Path(path)
    size = path.stat().st_size
    scan = McapScan(path, size, mcap_is_closed(path))
    with open(path, "rb") as stream:
        if stream.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{path}: not an MCAP file (bad magic)")
        head = stream.read(RECORD_PREFIX)
        if len(head) < RECORD_PREFIX or head[0] != OP_HEADER:
            raise BagError(f"{path}: not an MCAP file (no header record)")
        position = stream.seek(_U64.unpack_from(head, 1)[0], os.SEEK_CUR)
        if position > size:
            raise BagError(f"{path}: not an MCAP file (torn header record)")
        scan.data_end = position
        while position + RECORD_PREFIX <= size:
            head = stream.read(RECORD_PREFIX)
            op, (length,) = head[0], _U64.unpack_from(head, 1)
            end = position + RECORD_PREFIX + length
            if op in (OP_DATA_END, OP_FOOTER) or length > MAX_RECORD_BYTES or end > size:
                break  # the end of the data section, or the torn tail
            if op in (OP_CHUNK, OP_MESSAGE, OP_CHANNEL):
                record = stream.read(length)
                counted = McapScan(path, size, scan.closed)
                try:
                    if op == OP_CHUNK:
                        _scan_records(_chunk_content(record), counted)
                    else:
                        _scan_records(head + record, counted)
                except (ValueError, struct.error, ReaderError):
                    break  # a corrupt record ends what can be trusted
                scan.chunks += op == OP_CHUNK
                scan.topics.update(counted.topics)
                for channel, count in counted.counts.items():
                    scan.counts[channel] = scan.counts.get(channel, 0) + count
                if counted.messages:
                    scan.first_ns = (
                        counted.first_ns
                        if not scan.messages
                        else min(scan.first_ns, counted.first_ns)
                    )
                    scan.last_ns = max(scan.last_ns, counted.last_ns)
                    scan.messages += counted.messages
            else:
                stream.seek(length, os.SEEK_CUR)
            position = scan.data_end = end
    return scan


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


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    bag : the readable bag (the input, or the copy).
    repaired : MCAP files that had to be closed (empty: the bag was already closed).
    messages : messages in the recovered bag.
    first_ns, last_ns : receive times of the first / last message recovered, ns.
    dropped_bytes : bytes of torn tails discarded.
    listed_before : message_count of the metadata.yaml found (None: none or unreadable), i.e.
        what the recorder had synced when it last rewrote it.
    topic_counts : topic -> messages recovered.
    """

    bag: Path
    repaired: tuple[str, ...]
    messages: int
    first_ns: int
    last_ns: int
    dropped_bytes: int
    listed_before: int | None
    topic_counts: dict[str, int]

    def describe(self) -> str:
        """One line for a report."""
        if not self.repaired:
            return f"bag closed cleanly: {self.messages} messages, nothing to recover"
        span = (self.last_ns - self.first_ns) * 1e-9 if self.messages else 0.0
        listed = (
            ""
            if self.listed_before is None
            else f"; its metadata.yaml listed {self.listed_before}"
        )
        return (
            f"bag was not closed (writer killed?): recovered {self.messages} messages over "
            f"{span:.3f} s from {', '.join(self.repaired)}, dropped a torn tail of "
            f"{self.dropped_bytes} bytes{listed}"
        )


def _old_metadata(bag: Path) -> dict | None:
    try:
        document = yaml.safe_load((bag / METADATA_NAME).read_text())
        return document["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, TypeError, KeyError, UnicodeDecodeError):
        return None


def _mcap_file(bag: Path, old: dict | None) -> Path:
    listed = []
    if old is not None and isinstance(old.get("relative_file_paths"), list):
        listed = [bag / Path(str(p)).name for p in old["relative_file_paths"]]
    files = [f for f in listed if f.suffix == ".mcap" and f.is_file()] or sorted(
        bag.glob("*.mcap")
    )
    if not files:
        raise BagError(f"{bag}: not a rosbag2 bag (no metadata.yaml and no .mcap file)")
    if len(files) > 1:
        raise BagError(
            f"{bag}: {len(files)} MCAP files; recovery handles one-file bags (the recorder's)"
        )
    return files[0]


def needs_recovery(bag: str | os.PathLike) -> bool:
    """True when a bag directory (or .mcap file) has an unclosed MCAP file, or an MCAP file
    but no metadata.yaml.
    """
    bag = Path(bag)
    if bag.is_file():
        return bag.suffix == ".mcap" and not mcap_is_closed(bag)
    mcaps = sorted(bag.glob("*.mcap"))
    if not mcaps:
        return False
    return not (bag / METADATA_NAME).is_file() or not all(mcap_is_closed(f) for f in mcaps)


def _type_hashes(old: dict | None) -> dict[tuple[str, str], str]:
    hashes = {}
    for entry in (old or {}).get("topics_with_message_count") or []:
        try:
            meta = entry["topic_metadata"]
            hashes[(str(meta["name"]), str(meta["type"]))] = str(
                meta.get("type_description_hash", "")
            )
        except (TypeError, KeyError):
            continue
    return hashes


def recover_bag(bag: str | os.PathLike, output: str | os.PathLike | None = None) -> Recovery:
    """Close the unclosed MCAP file of a bag directory (or a lone .mcap file) and rebuild the
    bag's metadata.yaml from its content; in place, or into ``output`` (a new directory; the
    bag is then not modified). A closed bag with its metadata is left as it is.

    Raises :class:`BagError` when the path is no (one-file) MCAP bag or ``output`` exists.
    """
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag}: no such file or directory")
    if output is not None and Path(output).exists():
        raise BagError(f"{output}: already exists, not overwriting it")
    single = bag.is_file()
    old = None if single else _old_metadata(bag)
    source = bag if single else _mcap_file(bag, old)
    scan = scan_mcap(source)
    target_dir = None if single else (bag if output is None else Path(output))
    if output is not None:
        Path(output).mkdir(parents=True)
    file = source if output is None else Path(output) / source.name
    if not scan.closed:
        close_mcap(source, scan, None if output is None else file)
    elif output is not None:
        shutil.copyfile(source, file)
    try:
        reader = Reader(file)
        reader.open()
    except Exception as error:  # rosbags raises several kinds for corrupt files
        raise BagError(
            f"{file}: unreadable after recovery: {type(error).__name__}: {error}"
        ) from None
    try:
        hashes = _type_hashes(old)
        connections = [
            c._replace(digest=hashes.get((c.topic, c.msgtype), c.digest))
            for c in reader.connections
        ]
        counts = {c.id: c.msgcount for c in connections}
        total = sum(counts.values())
        first, last = (reader.start_time, reader.end_time - 1) if total else (0, 0)
    finally:
        reader.close()
    if target_dir is not None and (not scan.closed or old is None or output is not None):
        write_metadata(target_dir, metadata_document(file.name, connections, counts, first, last))
    topic_counts: dict[str, int] = {}
    for c in connections:
        topic_counts[c.topic] = topic_counts.get(c.topic, 0) + counts[c.id]
    listed = (
        old.get("message_count")
        if old is not None and isinstance(old.get("message_count"), int)
        else None
    )
    repaired = () if scan.closed else (source.name,)
    return Recovery(
        target_dir or file, repaired, total, first, last, scan.dropped_bytes, listed, topic_counts
    )


__all__ = [
    "McapScan",
    "Recovery",
    "close_mcap",
    "mcap_is_closed",
    "needs_recovery",
    "recover_bag",
    "scan_mcap",
]
