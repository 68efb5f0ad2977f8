"""Bags against damage (issue 16 item 9): bounded, non-blocking reads of metadata.yaml and the
MCAP, one-line refusals, ``--recover`` that rebuilds metadata whatever it holds, chunk CRCs, and
a recovery that drops corrupt chunks and messages and keeps every intact record.

Bags are written with the recorder's writer (:class:`DurableWriter`: chunk CRCs) or, for a file
from a writer without CRCs, with rosbags' own ``Writer``; each message is its own number, so
what is recovered is checked message by message. Damage is made at known record offsets.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import struct
import zlib

import pytest

pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
import yaml  # noqa: E402

from modquad_common.bounded_reader import MAX_NESTING_DEPTH  # noqa: E402
from modquad_sim.bag_durability import CHUNK_BYTES_RANGE, DurableWriter  # noqa: E402
from modquad_sim.bag_io import (  # noqa: E402
    bag_summary,
    BagError,
    MAX_BAG_METADATA_BYTES,
    MAX_BAG_VERSION,
    MessageTypes,
    open_bag,
    read_bag_metadata,
    RECOVER_HINT,
)
from modquad_sim.bag_recovery import (  # noqa: E402
    DAMAGED_SUFFIX,
    needs_recovery,
    recover_bag,
    scan_mcap,
)
from modquad_sim.inspect_cli import main as inspect_main  # noqa: E402

TOPIC, TYPE = "/numbers", "std_msgs/msg/UInt32"
T0, DT = 1_000_000_000, 1_000_000  # ns: receive time of message 0, and between messages
COUNT = 2000


def payload(k: int) -> bytes:
    return b"\x00\x01\x00\x00" + int(k).to_bytes(4, "little")


def write_bag(path: Path, count: int = COUNT, close: bool = True, crc: bool = True) -> Path:
    """A bag of ``count`` numbered messages in many small chunks (``crc``: the recorder's
    writer; else rosbags' Writer, which writes chunk CRC 0). Unclosed = what a SIGKILL leaves
    after the last sync (no summary, no footer).
    """
    msgdef, digest = MessageTypes().definition(TYPE)
    if crc:
        writer = DurableWriter(path, chunk_bytes=CHUNK_BYTES_RANGE[0])
    else:
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connection = writer.add_connection(TOPIC, TYPE, msgdef=msgdef, rihs01=digest)
    for k in range(count):
        writer.write(connection, T0 + k * DT, payload(k))
        if not crc and k % 100 == 99:
            writer.storage.close_chunk()  # rosbags' own chunks are 1 MiB: make many
    if close:
        writer.close()
    elif crc:
        writer.sync()
        writer.abort()  # the file as a SIGKILL after the sync leaves it, without summary
    else:
        writer.storage.close_chunk()
        writer.abort()
    return path


def numbers(bag: Path) -> list[int]:
    with AnyReader([bag]) as reader:
        return [int.from_bytes(bytes(raw[4:8]), "little") for _, _, raw in reader.messages()]


def chunks(mcap: Path) -> list[tuple[int, int]]:
    """(offset, content length) of every chunk record of the data section."""
    data = mcap.read_bytes()
    position, found = 8, []
    while position + 9 <= len(data):
        op, length = data[position], struct.unpack_from("<Q", data, position + 1)[0]
        if op in (0x0F, 0x02):
            break
        if op == 0x06:
            found.append((position, length))
        position += 9 + length
    return found


def chunk_messages(mcap: Path, offset: int) -> int:
    """Messages in the (uncompressed) chunk record at ``offset``."""
    data = mcap.read_bytes()
    (length,) = struct.unpack_from("<Q", data, offset + 1)
    content = data[offset + 9 + 40 : offset + 9 + length]
    position = count = 0
    while position < len(content):
        count += content[position] == 0x05
        position += 9 + struct.unpack_from("<Q", content, position + 1)[0]
    return count


@pytest.fixture(scope="module")
def closed_bag(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("pristine") / "bag")


def copy_of(bag: Path, tmp_path: Path, name: str = "copy") -> Path:
    target = tmp_path / name
    shutil.copytree(bag, target, symlinks=True)
    return target


# ------------------------------------------------------------------ chunk CRCs


def test_the_recorders_writer_puts_a_crc_in_every_chunk(closed_bag):
    mcap = closed_bag / "bag.mcap"
    data = mcap.read_bytes()
    found = chunks(mcap)
    assert len(found) > 10
    for offset, length in found:
        start = offset + 9
        _, _, size, crc = struct.unpack_from("<QQQI", data, start)
        (name_length,) = struct.unpack_from("<I", data, start + 28)
        body = start + 32 + name_length + 8
        assert crc != 0 and crc == zlib.crc32(data[body : start + length])
        assert size == start + length - body  # uncompressed
    assert numbers(closed_bag) == list(range(COUNT))  # rosbags checks them on reading


# ------------------------------------------------------------------ damaged metadata.yaml


def damaged_metadata_cases(metadata: str) -> dict[str, str | bytes]:
    document = yaml.safe_load(metadata)

    def edited(path: list, value: object) -> str:
        copy = yaml.safe_load(metadata)
        target = copy["rosbag2_bagfile_information"]
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        return yaml.safe_dump(copy)

    assert document["rosbag2_bagfile_information"]["version"] == MAX_BAG_VERSION
    return {
        "information-5": "rosbag2_bagfile_information: 5\n",
        "a-list": "- 1\n- 2\n",
        "alias-bomb": "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"{c}: &{c} [{', '.join([f'*{p}'] * 10)}]\n"
            for p, c in zip("abcdefgh", "bcdefghi", strict=True)
        ),
        "nesting": "[" * (MAX_NESTING_DEPTH * 300) + "]" * (MAX_NESTING_DEPTH * 300),
        "empty": "",
        "binary": bytes(range(256)) * 8,
        "version-above": edited(["version"], MAX_BAG_VERSION + 90),
        "outside": edited(["relative_file_paths"], ["../../../../etc/passwd"]),
        "count-text": edited(["message_count"], "many"),
        "topics-number": edited(["topics_with_message_count"], 7),
        "storage": edited(["storage_identifier"], "bogus"),
        "oversized": "rosbag2_bagfile_information:\n  custom_data:\n"
        + "".join(f"    k{k}: {'v' * 60}\n" for k in range(MAX_BAG_METADATA_BYTES // 60)),
    }


@pytest.mark.parametrize(
    "case",
    [
        "information-5",
        "a-list",
        "alias-bomb",
        "nesting",
        "empty",
        "binary",
        "version-above",
        "outside",
        "count-text",
        "topics-number",
        "storage",
        "oversized",
    ],
)
def test_a_damaged_metadata_is_refused_in_one_line_and_recover_rebuilds_it(
    closed_bag, tmp_path, case
):
    bag = copy_of(closed_bag, tmp_path)
    content = damaged_metadata_cases((closed_bag / "metadata.yaml").read_text())[case]
    target = bag / "metadata.yaml"
    target.write_bytes(content) if isinstance(content, bytes) else target.write_text(content)
    with pytest.raises(BagError) as refused:
        with open_bag(bag):
            pass
    message = str(refused.value)
    assert "\n" not in message and RECOVER_HINT in message and len(message) < 600
    assert not needs_recovery(bag)  # an intact, closed MCAP: only --recover touches it
    recovery = recover_bag(bag)
    assert recovery.metadata_rebuilt and not recovery.repaired and recovery.messages == COUNT
    assert read_bag_metadata(bag)["message_count"] == COUNT
    assert numbers(bag) == list(range(COUNT))


def test_metadata_and_mcap_that_are_no_regular_files_are_refused_without_blocking(
    closed_bag, tmp_path
):
    fifo_metadata = copy_of(closed_bag, tmp_path, "fifo_metadata")
    (fifo_metadata / "metadata.yaml").unlink()
    os.mkfifo(fifo_metadata / "metadata.yaml")
    zero_metadata = copy_of(closed_bag, tmp_path, "zero_metadata")
    (zero_metadata / "metadata.yaml").unlink()
    (zero_metadata / "metadata.yaml").symlink_to("/dev/zero")
    fifo_mcap = copy_of(closed_bag, tmp_path, "fifo_mcap")
    (fifo_mcap / "bag.mcap").unlink()
    os.mkfifo(fifo_mcap / "bag.mcap")
    zero_mcap = copy_of(closed_bag, tmp_path, "zero_mcap")
    (zero_mcap / "bag.mcap").unlink()
    (zero_mcap / "bag.mcap").symlink_to("/dev/zero")
    for bag in (fifo_metadata, zero_metadata, fifo_mcap, zero_mcap):
        with pytest.raises(BagError, match="regular file"):
            with open_bag(bag):
                pass
    for bag in (fifo_mcap, zero_mcap):
        with pytest.raises(BagError, match="regular file"):
            recover_bag(bag)
    # a metadata.yaml that is a FIFO or /dev/zero is replaced (renamed over, not written into)
    for bag in (fifo_metadata, zero_metadata):
        assert recover_bag(bag).messages == COUNT and numbers(bag) == list(range(COUNT))
        assert (bag / "metadata.yaml").is_file() and not (bag / "metadata.yaml").is_symlink()


def test_the_inspector_refuses_in_one_line_and_recovers_with_recover(closed_bag, tmp_path, capsys):
    bag = copy_of(closed_bag, tmp_path)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: 5\n")
    assert inspect_main([str(bag), "--topic-list"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("modquad-inspect: error:")
    assert inspect_main([str(bag), "--topic-list", "--recover"]) == 0
    out = capsys.readouterr().out
    assert f"{COUNT}" in out and "metadata.yaml rebuilt from the MCAP" in out


# ------------------------------------------------------------------ damaged MCAP


def test_a_flipped_byte_in_a_chunk_is_detected_and_only_that_chunk_is_dropped(
    closed_bag, tmp_path
):
    bag = copy_of(closed_bag, tmp_path)
    mcap = bag / "bag.mcap"
    offset, length = chunks(mcap)[len(chunks(mcap)) // 2]
    lost = chunk_messages(mcap, offset)
    data = bytearray(mcap.read_bytes())
    data[offset + 9 + length - 2] ^= 0x55  # the value of the chunk's last message
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match="checksum"):
        with open_bag(bag) as reader:
            bag_summary(reader, bag)
    recovery = recover_bag(bag)
    assert recovery.corrupt_chunks == 1 and recovery.corrupt_chunk_messages == lost > 0
    assert recovery.rewritten and recovery.kept_original == bag / f"bag.mcap{DAMAGED_SUFFIX}"
    got = numbers(bag)
    assert len(got) == recovery.messages == COUNT - lost
    missing = sorted(set(range(COUNT)) - set(got))
    assert missing == list(range(missing[0], missing[0] + lost))  # exactly that chunk's messages
    assert "1 corrupt chunk(s)" in recovery.describe()


def test_framing_lost_in_a_chunk_length_is_found_again_at_the_next_chunk(closed_bag, tmp_path):
    bag = copy_of(closed_bag, tmp_path)
    mcap = bag / "bag.mcap"
    found = chunks(mcap)
    offset, _ = found[len(found) // 2]
    lost = chunk_messages(mcap, offset)
    data = bytearray(mcap.read_bytes())
    data[offset + 1 + 5] ^= 0x10  # the length now runs far past the file
    mcap.write_bytes(bytes(data))
    scan = scan_mcap(mcap)
    assert scan.skipped_bytes > 0 and scan.messages == COUNT - lost
    recovery = recover_bag(bag)
    assert recovery.messages == COUNT - lost and len(set(numbers(bag))) == COUNT - lost


@pytest.mark.parametrize("closed", [False, True])
def test_a_flipped_log_time_without_crcs_costs_one_message_not_the_bag(tmp_path, closed):
    """The issue's case: a bag of a writer without chunk CRCs, one log_time byte flipped. The
    message's time then lies outside its chunk's range: it alone is dropped.
    """
    bag = write_bag(tmp_path / "legacy", close=closed, crc=False)
    mcap = bag / "legacy.mcap"
    offset, _ = chunks(mcap)[3]
    data = bytearray(mcap.read_bytes())
    assert struct.unpack_from("<I", data, offset + 9 + 24)[0] == 0  # no CRC
    first = offset + 9 + 40 + 9  # the first record of this chunk: a message
    assert data[first - 9] == 0x05
    data[first + 2 + 4 + 7] ^= 0x40  # the top byte of its log time
    mcap.write_bytes(bytes(data))
    recovery = recover_bag(bag)
    assert recovery.bad_messages == 1 and recovery.messages == COUNT - 1
    assert len(numbers(bag)) == COUNT - 1


def test_log_times_out_of_order_are_rewritten_indexed_and_read(tmp_path):
    """An unclosed bag whose messages are not in log-time order (rosbags refuses to scan such
    a file without an index): recovery rewrites it indexed, every message kept.
    """
    msgdef, digest = MessageTypes().definition(TYPE)
    bag = tmp_path / "unordered"
    writer = DurableWriter(bag, chunk_bytes=CHUNK_BYTES_RANGE[0])
    writer.open()
    connection = writer.add_connection(TOPIC, TYPE, msgdef=msgdef, rihs01=digest)
    order = [k ^ 1 for k in range(COUNT)]  # pairs swapped: 1, 0, 3, 2, ...
    for k in order:
        writer.write(connection, T0 + k * DT, payload(k))
    writer.sync()
    writer.abort()
    assert not scan_mcap(bag / "unordered.mcap").ordered
    recovery = recover_bag(bag)
    assert recovery.rewritten and recovery.messages == COUNT
    assert sorted(numbers(bag)) == list(range(COUNT))


def test_an_unclosed_intact_bag_is_only_closed(tmp_path):
    bag = write_bag(tmp_path / "killed", close=False)
    assert needs_recovery(bag)
    recovery = recover_bag(bag)
    assert recovery.repaired == ("killed.mcap",) and not recovery.rewritten
    assert recovery.kept_original is None and numbers(bag) == list(range(COUNT))
