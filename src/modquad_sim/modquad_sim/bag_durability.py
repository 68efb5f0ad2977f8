"""A rosbag2 (MCAP) writer that a SIGKILL costs at most one sync period of data (no rclpy).

rosbags' MCAP writer keeps each chunk in memory until it passes 1 MiB and writes the summary,
footer and metadata.yaml only at ``close()``: a killed process leaves no metadata.yaml, an MCAP
without footer, and loses the whole pending chunk (all of a recording shorter than 1 MiB).
:class:`DurableWriter` keeps rosbags' record layout and adds, for crash tolerance:

* **bounded chunks**: a chunk is written out once it holds ``chunk_bytes`` (default
  :data:`DEFAULT_CHUNK_BYTES`), with the CRC-32 of its records (rosbags writes none), so a
  damaged chunk is detected by readers and dropped alone by :mod:`.bag_recovery`;
* **sync**: :meth:`DurableWriter.sync` writes the pending chunk even if small and flushes the
  file to the kernel (what a SIGKILL cannot take back), then fsyncs it and rewrites
  ``metadata.yaml`` atomically (temporary file, fsync, rename, fsync of the directory: what a
  power loss cannot take back). With ``wait=False`` the fsyncs and the metadata (about 20 ms on a
  busy disk) run in a worker thread, so the caller's executor keeps taking messages. The
  recorder syncs every sync period, so after a SIGKILL the bag holds every message received up
  to the last sync, a metadata.yaml listing (nearly) them, and an MCAP whose complete records
  :mod:`.bag_recovery` closes (as ``ros2 bag reindex`` / ``mcap recover`` would) for any reader;
* metadata.yaml **from the start**: :meth:`DurableWriter.open` syncs once, so even a bag killed
  before its first message is a readable (empty) bag.

``close()`` is rosbags' own: summary, footer and the final metadata.yaml.
"""

from __future__ import annotations

import os
from pathlib import Path
import struct
import threading
from typing import cast, Literal
import zlib

from rosbags.interfaces import Connection, ConnectionExtRosbag2
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
import yaml

#: Bytes of serialised records after which a chunk is written out (rosbags' own is 1 MiB).
DEFAULT_CHUNK_BYTES = 256 * 1024
#: Smallest and largest accepted chunk bound, bytes.
CHUNK_BYTES_RANGE = (4 * 1024, 64 * 1024 * 1024)
#: rosbag2 metadata format written (Jazzy).
BAG_VERSION: Literal[9] = 9
METADATA_NAME = "metadata.yaml"
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's: 5x faster


#: Offset of the CRC field in a chunk record: opcode + length, then start, end, size (uint64).
_CHUNK_CRC_OFFSET = 1 + 8 + 3 * 8
_CRC = struct.Struct("<I")


class BoundedChunkMcapWriter(McapWriter):
    """rosbags' MCAP storage writer with a chunk bound of ``chunk_bytes``, :meth:`sync`, and
    chunk CRCs: rosbags writes CRC 0 ("none"), so corruption inside a chunk would be invisible
    to readers and to recovery; here every chunk carries the CRC-32 of its records.
    """

    chunk_bytes: int = DEFAULT_CHUNK_BYTES

    def close_chunk(self) -> None:
        """Rosbags' close_chunk, then the chunk's CRC-32 written into its header."""
        with self.chunk.bio.getbuffer() as records:
            crc = zlib.crc32(records)
        start = self.bio.tell()
        super().close_chunk()
        end = self.bio.tell()
        self.bio.seek(start + _CHUNK_CRC_OFFSET)
        self.bio.write(_CRC.pack(crc))
        self.bio.seek(end)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one message to the pending chunk; write the chunk out once it is full."""
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() >= self.chunk_bytes:
            self.close_chunk()

    def flush(self) -> None:
        """Write the pending chunk (schemas and channels too) and hand the file to the kernel."""
        if self.chunk.bio.tell():
            self.close_chunk()
        self.bio.flush()


def write_metadata(bag: Path, document: dict) -> None:
    """Replace ``bag/metadata.yaml`` by ``document`` atomically and durably: a crash at any
    point leaves the previous or the new file, never a torn one.
    """
    target = bag / METADATA_NAME
    temporary = target.with_suffix(".yaml.tmp")
    with open(temporary, "w", encoding="utf-8") as stream:
        yaml.dump(document, stream, Dumper=_DUMPER, default_flow_style=False, sort_keys=False)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, target)
    directory = os.open(bag, os.O_RDONLY)
    try:
        os.fsync(directory)  # the rename itself
    finally:
        os.close(directory)


def metadata_document(
    file_name: str,
    connections: list[Connection],
    counts: dict[int, int],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str] | None = None,
) -> dict:
    """The rosbag2 (version 9) metadata of one MCAP file, as rosbags' Writer writes it.

    Parameters
    ----------
    file_name : the MCAP file's name (relative to the bag directory).
    connections : the bag's connections in channel-id order.
    counts : connection id -> message count.
    start_ns, end_ns : receive times of the first and last message, ns (ignored without messages).
    """
    total = sum(counts.get(c.id, 0) for c in connections)
    start = start_ns if total else 0
    duration = max(0, end_ns - start_ns) if total else 0
    topics = [
        {
            "topic_metadata": {
                "name": c.topic,
                "type": c.msgtype,
                "serialization_format": c.ext.serialization_format,
                "offered_qos_profiles": dump_qos_v9(list(c.ext.offered_qos_profiles)),
                "type_description_hash": c.digest,
            },
            "message_count": counts.get(c.id, 0),
        }
        for c in connections
        if isinstance(c.ext, ConnectionExtRosbag2)
    ]
    return {
        "rosbag2_bagfile_information": {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [file_name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],
            "custom_data": custom_data or None,
            "ros_distro": "rosbags",
        }
    }


class DurableWriter(Writer):
    """rosbags ``Writer`` (MCAP, rosbag2 version 9) with bounded chunks and :meth:`sync`.

    Parameters
    ----------
    path : bag directory (must not exist).
    chunk_bytes : chunk bound, bytes, within :data:`CHUNK_BYTES_RANGE`.
    """

    STORAGE_PLUGINS = {StoragePlugin.MCAP: BoundedChunkMcapWriter}

    def __init__(self, path: Path | str, *, chunk_bytes: int = DEFAULT_CHUNK_BYTES) -> None:
        low, high = CHUNK_BYTES_RANGE
        if not low <= chunk_bytes <= high:
            raise WriterError(f"chunk_bytes must be in [{low}, {high}] bytes, got {chunk_bytes}")
        super().__init__(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self.chunk_bytes = int(chunk_bytes)
        self.synced_messages = 0  # messages flushed to the kernel by the last sync
        self._worker: threading.Thread | None = None
        self._worker_error: OSError | None = None

    def open(self) -> None:
        """Create the bag directory and MCAP file; write metadata.yaml at once."""
        super().open()
        self._mcap().chunk_bytes = self.chunk_bytes
        self.sync()

    def _mcap(self) -> BoundedChunkMcapWriter:
        """The open storage (STORAGE_PLUGINS makes it a BoundedChunkMcapWriter)."""
        if self.storage is None:
            raise WriterError("Bag was not opened.")
        return cast(BoundedChunkMcapWriter, self.storage)

    def metadata(self) -> dict:
        """The metadata document of what was written so far."""
        return metadata_document(
            self._mcap().path.name,
            self.connections,
            self.counts,
            self.min_timestamp,
            self.max_timestamp,
            self.custom_data,
        )

    def sync(self, wait: bool = True) -> None:
        """Flush every message written so far to the kernel, then fsync the file and rewrite
        metadata.yaml: here (``wait``), or in a worker thread, skipped while the previous one
        still runs (the next sync catches up). Raises OSError (also one of the last worker).
        """
        if not self.storage:
            raise WriterError("Bag was not opened.")
        error, self._worker_error = self._worker_error, None
        if error is not None:
            raise error
        storage = self._mcap()
        storage.flush()
        self.synced_messages = sum(self.counts.values())
        fileno, document = storage.bio.fileno(), self.metadata()
        if wait:
            self._join()
            self._make_durable(fileno, document)
        elif self._worker is None or not self._worker.is_alive():
            self._worker = threading.Thread(
                target=self._durable_in_worker, args=(fileno, document), daemon=True
            )
            self._worker.start()

    def _make_durable(self, fileno: int, document: dict) -> None:
        os.fsync(fileno)
        write_metadata(self.path, document)

    def _durable_in_worker(self, fileno: int, document: dict) -> None:
        try:
            self._make_durable(fileno, document)
        except OSError as error:
            self._worker_error = error

    def _join(self) -> None:
        if self._worker is not None:
            self._worker.join()
            self._worker = None

    def close(self) -> None:
        """Wait for a running sync, then close as rosbags does (summary, footer, metadata)."""
        self._join()
        super().close()

    def abort(self) -> None:
        """Wait for a running sync, then close without summary and metadata."""
        self._join()
        super().abort()


__all__ = [
    "CHUNK_BYTES_RANGE",
    "DEFAULT_CHUNK_BYTES",
    "BoundedChunkMcapWriter",
    "DurableWriter",
    "metadata_document",
    "write_metadata",
]
