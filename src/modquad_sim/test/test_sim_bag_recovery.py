"""The crash-tolerant bag writer and the recovery of an unclosed MCAP, without ROS.

A SIGKILL leaves on disk exactly what the writer handed to the kernel: the file as read while the
writer object is still alive and unflushed. Counts are checked against what was written and
synced (numbered messages), cuts are made at known record boundaries.
"""

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader, AnyReaderError  # noqa: E402
from rosbags.rosbag2 import WriterError  # noqa: E402
import yaml  # noqa: E402

from modquad_sim.bag_durability import CHUNK_BYTES_RANGE, DurableWriter  # noqa: E402
from modquad_sim.bag_io import BagError, MessageTypes  # noqa: E402
from modquad_sim.bag_recovery import (  # noqa: E402
    mcap_is_closed,
    needs_recovery,
    recover_bag,
    scan_mcap,
)

TOPIC, TYPE = "/numbers", "std_msgs/msg/UInt32"
T0 = 1_000_000_000  # ns, receive time of message 0
DT = 1_000_000  # ns between messages


def payload(k: int) -> bytes:
    """CDR of std_msgs/UInt32 (little-endian encapsulation header, then the value)."""
    return b"\x00\x01\x00\x00" + int(k).to_bytes(4, "little")


def open_writer(path, chunk_bytes=CHUNK_BYTES_RANGE[1]):
    writer = DurableWriter(path, chunk_bytes=chunk_bytes)
    writer.open()
    msgdef, digest = MessageTypes().definition(TYPE)
    return writer, writer.add_connection(TOPIC, TYPE, msgdef=msgdef, rihs01=digest)


def write(writer, connection, first: int, last: int) -> None:
    for k in range(first, last):
        writer.write(connection, T0 + k * DT, payload(k))


def numbers(bag) -> list[int]:
    with AnyReader([bag]) as reader:
        return [int(reader.deserialize(raw, c.msgtype).data) for c, _, raw in reader.messages()]


def listed(bag) -> int:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
        "message_count"
    ]


def test_metadata_exists_from_the_start_and_follows_each_sync(tmp_path):
    bag = tmp_path / "bag"
    writer, connection = open_writer(bag)
    assert listed(bag) == 0
    write(writer, connection, 0, 30)
    assert listed(bag) == 0  # not synced yet
    writer.sync()
    assert listed(bag) == 30 == writer.synced_messages
    writer.close()
    assert (
        mcap_is_closed(bag / "bag.mcap") and listed(bag) == 30 and numbers(bag) == list(range(30))
    )
    assert not needs_recovery(bag)


def test_a_killed_writer_keeps_every_synced_message(tmp_path):
    bag = tmp_path / "bag"
    writer, connection = open_writer(bag)
    write(writer, connection, 0, 100)
    writer.sync()
    write(writer, connection, 100, 140)  # pending in memory: what a SIGKILL now loses
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    (crashed / "crashed.mcap").write_bytes((bag / "bag.mcap").read_bytes())  # what is on disk
    (crashed / "metadata.yaml").write_text(
        (bag / "metadata.yaml").read_text().replace("bag.mcap", "crashed.mcap")
    )
    writer.close()

    assert needs_recovery(crashed)
    with pytest.raises(AnyReaderError, match="magic"):  # rosbags refuses it: hence the recovery
        with AnyReader([crashed]):
            pass
    recovery = recover_bag(crashed)
    assert recovery.repaired == ("crashed.mcap",) and recovery.listed_before == 100
    assert recovery.messages == 100 and recovery.topic_counts == {TOPIC: 100}
    assert (recovery.first_ns, recovery.last_ns) == (T0, T0 + 99 * DT)
    assert numbers(crashed) == list(range(100))
    assert not needs_recovery(crashed)


def test_size_bounded_chunks_survive_without_a_sync(tmp_path):
    bag = tmp_path / "bag"
    writer, connection = open_writer(bag, chunk_bytes=CHUNK_BYTES_RANGE[0])
    write(writer, connection, 0, 2000)  # ~70 kB: many full chunks, never synced
    writer.storage.bio.flush()  # the OS got every full chunk (a sync would fsync it)
    copy = tmp_path / "copy"
    scan = scan_mcap(bag / "bag.mcap")
    assert not scan.closed and scan.chunks > 10
    recovery = recover_bag(bag, copy)
    got = numbers(copy)
    assert got == list(range(len(got))) and 2000 - len(got) <= 2 * CHUNK_BYTES_RANGE[0] // len(
        payload(0)
    )
    assert recovery.messages == len(got) == scan.messages
    writer.close()


@pytest.mark.parametrize(
    "where", ["inside_the_last_chunk", "after_the_last_chunk", "garbage_tail"]
)
def test_a_torn_tail_is_dropped_and_reported(tmp_path, where):
    bag = tmp_path / "bag"
    writer, connection = open_writer(bag)
    write(writer, connection, 0, 50)
    writer.sync()
    synced_size = (bag / "bag.mcap").stat().st_size
    write(writer, connection, 50, 80)
    writer.sync()
    full_size = (bag / "bag.mcap").stat().st_size
    data = (bag / "bag.mcap").read_bytes()
    writer.close()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    if where == "inside_the_last_chunk":
        cut, expected = data[: (synced_size + full_size) // 2], 50
    elif where == "after_the_last_chunk":
        cut, expected = data[:full_size], 80
    else:
        noise = np.random.default_rng(7).integers(0, 256, 300, dtype=np.uint8).tobytes()
        cut, expected = data[:synced_size] + noise, 50
    (crashed / "crashed.mcap").write_bytes(cut)
    recovery = recover_bag(crashed)
    assert recovery.messages == expected and numbers(crashed) == list(range(expected))
    assert recovery.dropped_bytes == len(cut) - (synced_size if expected == 50 else full_size)
    assert recovery.listed_before is None  # there was no metadata.yaml: rebuilt from the MCAP
    assert f"recovered {expected} messages" in recovery.describe()


def test_recovery_refuses_what_is_not_an_mcap_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no metadata.yaml and no .mcap"):
        recover_bag(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "bad.mcap").write_bytes(b"definitely not an mcap file")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(bad)
    with pytest.raises(BagError, match="no such file"):
        recover_bag(tmp_path / "missing")


def test_chunk_bound_outside_its_range_is_refused(tmp_path):
    for size in (CHUNK_BYTES_RANGE[0] - 1, CHUNK_BYTES_RANGE[1] + 1):
        with pytest.raises(WriterError, match="chunk_bytes"):
            DurableWriter(tmp_path / "bag", chunk_bytes=size)
