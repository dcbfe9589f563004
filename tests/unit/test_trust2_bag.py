"""Crash-safe bag metadata: SIGKILL, a full disk and a lost metadata.yaml leave a bag whose metadata.yaml parses and
counts exactly the messages its MCAP file holds (a SIGKILL in the one moment between a chunk's write and the rename
of metadata.yaml: all but that last chunk, the prepared metadata.yaml.tmp all of them); the file ends in whole
records but for part of the one a SIGKILL cut short; ``analysis reindex``."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
import time
import uuid
import warnings
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bag_samples import SENSOR, block

from rig_sim.bag import BagWriter, metafile
from rig_sim.bag.reader import Bag

ROOT = Path(__file__).resolve().parents[2]
TOPIC = "/suspension/sensors"
MAGIC_LEN = 8


def meta_counts(bag_dir: Path) -> tuple[int, dict[str, int]]:
    """(message_count, per-topic counts) of metadata.yaml -- it must parse."""
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info["message_count"], {t["topic_metadata"]["name"]: t["message_count"]
                                   for t in info["topics_with_message_count"]}


def file_counts(bag_dir: Path) -> dict[str, int]:
    """Messages per topic the MCAP file holds, as the reader reads them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with Bag(next(bag_dir.glob("*.mcap"))) as bag:
            return {name: info.count for name, info in bag.topics.items()}


def record_ends(path: Path) -> tuple[int, int]:
    """(end of the last whole record, file size) [bytes]: a plain walk of MCAP's opcode + u64 length framing."""
    data = path.read_bytes()
    pos = MAGIC_LEN
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    if data[pos:] == data[:MAGIC_LEN]:  # a finished file ends with the magic
        pos = len(data)
    return pos, len(data)


def last_chunk_counts(mcap_path: Path) -> dict[str, int]:
    """Messages per topic in the last chunk record of an MCAP file (a plain walk of its records, no summary)."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    names: dict[int, str] = {}
    last: dict[str, int] = {}
    with open(mcap_path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                inner = breakup_chunk(record) if isinstance(record, Chunk) else [record]
                counts: dict[str, int] = {}
                for r in inner:
                    if isinstance(r, Channel):
                        names[r.id] = r.topic
                    elif isinstance(r, Message):
                        counts[names[r.channel_id]] = counts.get(names[r.channel_id], 0) + 1
                if isinstance(record, Chunk):
                    last = counts
        except Exception:  # a killed writer's file has no footer: its records end without one
            pass
    return last


def _nonzero(counts: dict[str, int]) -> dict[str, int]:
    return {k: v for k, v in counts.items() if v}


def assert_consistent(bag_dir: Path) -> int:
    """metadata.yaml parses and counts exactly the messages of the MCAP file, which ends in a whole record; returns
    the count. A writer SIGKILLed while a chunk was being written leaves the prepared text in metadata.yaml.tmp (see
    rig_sim.bag.metafile), and then either the write was cut short (the file ends in part of that record, which the
    reader stops before: metadata.yaml counts the whole records) or it was done and only the rename was left (the
    tmp text counts the whole file, metadata.yaml the file without its last chunk, exactly)."""
    total, per_topic = meta_counts(bag_dir)
    in_file = file_counts(bag_dir)
    tmp = bag_dir / "metadata.yaml.tmp"
    if _nonzero(per_topic) != _nonzero(in_file) and tmp.exists():
        info = yaml.safe_load(tmp.read_text())["rosbag2_bagfile_information"]
        assert info["message_count"] == sum(in_file.values())
        assert _nonzero({t["topic_metadata"]["name"]: t["message_count"]
                         for t in info["topics_with_message_count"]}) == _nonzero(in_file)
        last = last_chunk_counts(next(bag_dir.glob("*.mcap")))
        assert last and _nonzero({k: per_topic.get(k, 0) + last.get(k, 0) for k in in_file}) == _nonzero(in_file)
        assert total == sum(in_file.values()) - sum(last.values())
    else:
        assert _nonzero(per_topic) == _nonzero(in_file)
        assert total == sum(in_file.values())
    end, size = record_ends(next(bag_dir.glob("*.mcap")))
    # part of a record after the last whole one only from a write under way (its metadata text prepared in the
    # tmp file): Linux may end a write of many pages early when SIGKILL arrives; the reader stops before that part
    assert end == size or tmp.exists(), f"the MCAP file ends in part of a record ({size - end} bytes after the " \
                                        "last whole one) with no write under way"
    return total


CHILD = textwrap.dedent(
    """
    import os, sys, time
    sys.path[:0] = [{root!r}, {tests!r}]
    from bag_samples import SENSOR, block
    from rig_sim.bag import BagWriter
    w = BagWriter({path!r}, chunk_size=20000, flush_interval=None)
    w.add_topic("/suspension/sensors", SENSOR)
    size, b = os.path.getsize(w.mcap_path), 0
    while True:
        w.write_message("/suspension/sensors", block(SENSOR, b * 100, 100), 10**9 + b)
        b += 1
        time.sleep(0.0005)  # a recorder's pace: chunks tens of ms apart, not back to back
        if os.path.getsize(w.mcap_path) != size:
            size = os.path.getsize(w.mcap_path)
            print(b, flush=True)
    """
)


@pytest.mark.parametrize("run", range(5))
def test_sigkill_leaves_metadata_that_counts_the_file(tmp_path: Path, run: int) -> None:
    """A writer SIGKILLed mid-chunk: metadata.yaml counts the chunks on disk (main: 0 messages, always)."""
    path = tmp_path / "killed"
    code = CHILD.format(root=str(ROOT), tests=str(ROOT / "tests"), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        chunks = [proc.stdout.readline() for _ in range(3 + run)]  # killed after 3..7 chunks, inside the next
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        proc.stdout.close()
    assert all(chunks), chunks
    assert assert_consistent(path) >= int(chunks[-1])


@pytest.fixture
def small_disk(tmp_path: Path):
    """A 2 MiB tmpfs (root only): a disk that fills up."""
    mnt = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.parametrize("run", range(5))
def test_disk_full_leaves_whole_records_and_matching_metadata(small_disk: Path, run: int) -> None:
    """Disk full mid-chunk: the failed write is cut off (main: a partial record of ~a chunk stayed), close()
    raises ENOSPC and metadata.yaml parses with the file's counts (main: invalid YAML, cut at 4096 bytes)."""
    path = small_disk / "full"
    w = BagWriter(path, chunk_size=60_000 + 7_000 * run, flush_interval=None)
    w.add_topic(TOPIC, SENSOR)
    with pytest.raises(OSError) as err:
        for b in range(100_000):
            w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b)
    assert err.value.errno == errno.ENOSPC
    with pytest.raises(OSError):
        w.close()
    assert assert_consistent(path) > 0


def test_metadata_after_every_chunk(tmp_path: Path) -> None:
    """While a bag is written, metadata.yaml on disk always counts exactly the messages in the file (main: 0)."""
    path = tmp_path / "live"
    seen = 0
    with BagWriter(path, chunk_size=20_000, flush_interval=None) as w:
        w.add_topic(TOPIC, SENSOR)
        size = w.mcap_path.stat().st_size
        for b in range(60):
            w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b)
            if w.mcap_path.stat().st_size != size:
                size = w.mcap_path.stat().st_size
                snap = tmp_path / f"snap{b}"
                shutil.copytree(path, snap)
                assert_consistent(snap)
                seen += 1
        assert w.metadata_writes >= seen >= 5
    assert meta_counts(path)[0] == 60


def test_metadata_write_failure_cuts_the_file_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No room for metadata.yaml after a chunk: the chunk is cut off again so file and metadata still agree."""
    path = tmp_path / "nometa"
    real = metafile.write_file
    calls = {"n": 0}

    def failing(p: Path, data: bytes, fsync: bool = False) -> None:
        calls["n"] += 1
        if calls["n"] >= 4:  # open, 2 chunks, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        real(p, data, fsync)

    monkeypatch.setattr(metafile, "write_file", failing)
    w = BagWriter(path, chunk_size=20_000, flush_interval=None)
    w.add_topic(TOPIC, SENSOR)
    with pytest.raises(OSError):
        for b in range(200):
            w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b)
    with pytest.raises(OSError):
        w.close()
    assert assert_consistent(path) > 0


def test_reindex_restores_a_deleted_metadata_yaml(tmp_path: Path) -> None:
    """``python -m analysis reindex BAG`` (main: invalid choice) rebuilds metadata.yaml equal to the writer's."""
    from analysis.cli import main

    path = tmp_path / "bag"
    with BagWriter(path, chunk_size=20_000, custom_data={"who": "test"}) as w:
        w.add_topic(TOPIC, SENSOR)
        w.add_topic("/rig/test", "rig_interfaces/msg/TestDescription")
        for b in range(30):
            w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b * 10**8)
    original = yaml.safe_load((path / "metadata.yaml").read_text())
    (path / "metadata.yaml").unlink()
    assert main(["reindex", str(path)]) == 0
    assert yaml.safe_load((path / "metadata.yaml").read_text()) == original


def test_reindex_of_a_killed_bag_counts_its_file(tmp_path: Path) -> None:
    """A metadata.yaml behind its file (as a SIGKILL between chunk and rename leaves it) is brought up to date."""
    from analysis.cli import main

    path = tmp_path / "behind"
    w = BagWriter(path, chunk_size=20_000, flush_interval=None)
    w.add_topic(TOPIC, SENSOR)
    for b in range(40):
        w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b)
    stale = (path / "metadata.yaml").read_text()
    w.close()
    (path / "metadata.yaml").write_text(stale)
    assert meta_counts(path)[0] < 40
    assert main(["reindex", str(path)]) == 0
    assert meta_counts(path) == (40, {TOPIC: 40})


def test_reindex_errors_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from analysis.cli import main

    (tmp_path / "empty").mkdir()
    for target in (tmp_path / "missing", tmp_path / "empty"):
        assert main(["reindex", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(target) in err and "Traceback" not in err


def test_metadata_writes_are_counted_and_timed(tmp_path: Path) -> None:
    """The periodic metadata write is measurable (bench/bench_metadata.py reports its share of a recorder's CPU)."""
    t0 = time.perf_counter()
    with BagWriter(tmp_path / "t", chunk_size=20_000, flush_interval=None) as w:
        w.add_topic(TOPIC, SENSOR)
        for b in range(50):
            w.write_message(TOPIC, block(SENSOR, b * 100, 100), 10**9 + b)
    assert w.metadata_writes >= 5 and 0 < w.metadata_seconds < time.perf_counter() - t0
