"""Bag recovery on the three cases issue 20 found untested: a torn tail that ends in the MCAP
magic bytes, the first / last log times a scan and a recovery report, and a cleanly closed bag
whose metadata.yaml was deleted.

Each test's docstring names the bug it was written to catch (checked by planting it).
"""

import pytest

pytest.importorskip("rosbags")

from test_sim_bag_recovery import DT, numbers, open_writer, T0, write  # noqa: E402
import yaml  # noqa: E402

from modquad_sim.bag_io import BagError  # noqa: E402
from modquad_sim.bag_recovery import (  # noqa: E402
    DAMAGED_SUFFIX,
    MAGIC,
    mcap_is_closed,
    needs_recovery,
    recover_bag,
    scan_mcap,
)


@pytest.fixture
def synced_then_closed(tmp_path):
    """(bytes on disk after 50 synced messages, after 80, the closed file's bytes); the bag
    directory ``tmp_path / "source"`` keeps its metadata.yaml (80 messages listed).
    """
    bag = tmp_path / "source"
    writer, connection = open_writer(bag)
    write(writer, connection, 0, 50)
    writer.sync()
    synced = (bag / "source.mcap").read_bytes()
    write(writer, connection, 50, 80)
    writer.sync()
    full = (bag / "source.mcap").read_bytes()
    writer.close()
    return synced, full, (bag / "source.mcap").read_bytes()


@pytest.mark.parametrize("tail", [MAGIC, b"\x07" * 100 + MAGIC, MAGIC[:-1]])
def test_a_torn_tail_ending_in_the_magic_is_not_a_closed_file(tmp_path, synced_then_closed, tail):
    """Catches "closed" decided by the end magic alone (the footer opcode check dropped from
    ``mcap_is_closed`` or the scan): a killed writer's file whose torn tail happens to end in
    the 8 magic bytes is unclosed, needs recovery, and recovers its 50 synced messages with the
    tail dropped.
    """
    synced, _, _ = synced_then_closed
    bag = tmp_path / "crashed"
    bag.mkdir()
    (bag / "crashed.mcap").write_bytes(synced + tail)
    assert not mcap_is_closed(bag / "crashed.mcap")
    scan = scan_mcap(bag / "crashed.mcap")
    assert not scan.closed and scan.messages == 50
    assert scan.dropped_bytes == len(tail)
    assert needs_recovery(bag)
    recovery = recover_bag(bag)
    assert recovery.repaired == ("crashed.mcap",)
    assert recovery.messages == 50 and recovery.dropped_bytes == len(tail)
    assert numbers(bag) == list(range(50))
    assert mcap_is_closed(bag / "crashed.mcap") and not needs_recovery(bag)


def test_scan_and_recovery_report_the_first_and_last_log_times(tmp_path, synced_then_closed):
    """Catches the reported time span wrong (first = the last message's time, last = the
    first's, a min / max swapped, an off-by-one message, the end time not inclusive): a
    scan and a recovery of known messages report exactly T0 and T0 + 79 DT (synced 50: T0 +
    49 DT); written out of order, the scan reports the smallest and the largest.
    """
    synced, full, closed = synced_then_closed
    for data, count in ((synced, 50), (full, 80), (closed, 80)):
        bag = tmp_path / f"bag{count}{len(data)}"
        bag.mkdir()
        (bag / "b.mcap").write_bytes(data)
        scan = scan_mcap(bag / "b.mcap")
        assert (scan.first_ns, scan.last_ns, scan.messages) == (T0, T0 + (count - 1) * DT, count)
        recovery = recover_bag(bag)
        assert (recovery.first_ns, recovery.last_ns) == (T0, T0 + (count - 1) * DT)
        if recovery.repaired:
            assert f"over {(count - 1) * DT * 1e-9:.3f} s" in recovery.describe()
    # out of order: log times 30, 10, 50, 20 (x DT after T0)
    bag = tmp_path / "unordered"
    writer, connection = open_writer(bag)
    for k in (30, 10, 50, 20):
        writer.write(connection, T0 + k * DT, b"\x00\x01\x00\x00" + k.to_bytes(4, "little"))
    writer.close()
    scan = scan_mcap(bag / "unordered.mcap")
    assert (scan.first_ns, scan.last_ns) == (T0 + 10 * DT, T0 + 50 * DT)
    assert scan.messages == 4
    # no message: both 0
    empty = tmp_path / "empty"
    writer, _ = open_writer(empty)
    writer.close()
    scan = scan_mcap(empty / "empty.mcap")
    assert (scan.first_ns, scan.last_ns, scan.messages) == (0, 0, 0)


def test_a_closed_bag_without_its_metadata_gets_it_back_and_keeps_its_mcap(
    tmp_path, synced_then_closed
):
    """Catches a cleanly closed bag whose metadata.yaml was deleted taken as intact (not
    needing recovery) or as damaged (its MCAP rewritten or closed again): it needs recovery,
    the MCAP stays byte for byte, metadata.yaml is rebuilt with every message and the time
    span, and the bag reads in full.
    """
    _, _, closed = synced_then_closed
    bag = tmp_path / "clean"
    bag.mkdir()
    (bag / "clean.mcap").write_bytes(closed)
    assert mcap_is_closed(bag / "clean.mcap")
    assert needs_recovery(bag)  # no metadata.yaml: not readable as a rosbag2 bag
    recovery = recover_bag(bag)
    assert recovery.repaired == () and recovery.messages == 80
    assert recovery.listed_before is None and recovery.dropped_bytes == 0
    assert (bag / "clean.mcap").read_bytes() == closed
    assert recovery.describe().startswith("bag closed cleanly: 80 messages")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 80
    assert info["relative_file_paths"] == ["clean.mcap"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == 79 * DT
    assert numbers(bag) == list(range(80))
    assert not needs_recovery(bag)


def test_lost_framing_between_chunks_is_skipped_and_reported(tmp_path, synced_then_closed):
    """Catches the report of a damaged bag losing its parts (the skipped bytes, the rewrite
    and the kept original, what the old metadata.yaml listed: a skipped ``if`` in
    ``Recovery.describe``) and the resynchronisation after lost framing: 300 bytes of noise
    between two chunks cost no message and are counted.
    """
    synced, full, _ = synced_then_closed
    noise = b"\xff" + bytes(range(256)) + b"\x00" * 43  # an unknown opcode first: framing lost
    bag = tmp_path / "crashed"
    bag.mkdir()
    (bag / "crashed.mcap").write_bytes(synced + noise + full[len(synced) :])
    metadata = (tmp_path / "source" / "metadata.yaml").read_text()
    (bag / "metadata.yaml").write_text(metadata.replace("source.mcap", "crashed.mcap"))
    recovery = recover_bag(bag)
    assert recovery.messages == 80 and recovery.skipped_bytes == len(noise)
    assert recovery.rewritten and recovery.listed_before == 80
    assert recovery.kept_original == bag / f"crashed.mcap{DAMAGED_SUFFIX}"
    text = recovery.describe()
    assert text.startswith("bag was damaged: recovered 80 messages")
    for part in (
        f"skipped {len(noise)} unreadable bytes",
        f"rewrote the MCAP from its intact records, indexed (the original kept as "
        f"crashed.mcap{DAMAGED_SUFFIX})",
        "its metadata.yaml listed 80",
        "metadata.yaml rebuilt from the MCAP",
    ):
        assert part in text, (part, text)
    assert numbers(bag) == list(range(80))


def test_what_is_no_bag_or_too_short_is_told_apart(tmp_path, synced_then_closed):
    """Catches the short-file and no-MCAP guards skipped: a directory without an MCAP needs no
    recovery, a file shorter than magic + footer is not closed (not read before its start), and
    a header record longer than the file is refused as a torn header.
    """
    (tmp_path / "empty").mkdir()
    assert not needs_recovery(tmp_path / "empty")
    short = tmp_path / "short.mcap"
    short.write_bytes(MAGIC + b"\x01")
    assert not mcap_is_closed(short)
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(MAGIC + b"\x01" + (10**6).to_bytes(8, "little") + b"\x00" * 8)
    with pytest.raises(BagError, match="torn header record"):
        scan_mcap(torn)
