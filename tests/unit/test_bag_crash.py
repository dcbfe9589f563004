"""A recording process SIGKILLed mid-way leaves a bag our reader reads up to the last finished chunk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bag_samples import value

from analysis.reader import BagWarning, open_bag

ROOT = Path(__file__).resolve().parents[2]
N = 100

CHILD = textwrap.dedent(
    """
    import os, sys, time
    sys.path[:0] = [{root!r}, {tests!r}]
    from bag_samples import SENSOR, block
    from rig_sim.bag import BagWriter
    w = BagWriter({path!r}, chunk_size={chunk_size}, flush_interval={flush_interval})
    w.add_topic("/suspension/sensors", SENSOR)
    size = os.path.getsize(w.mcap_path)
    b = 0
    while True:
        w.write_message("/suspension/sensors", block(SENSOR, b * {n}, {n}), 10**9 + b)
        b += 1
        new = os.path.getsize(w.mcap_path)
        if new != size:  # a chunk reached the file: blocks 0..b-1 are on disk
            size = new
            print(b, flush=True)
        time.sleep({sleep})
    """
)


@pytest.mark.parametrize(
    ("chunk_size", "flush_interval", "sleep"),
    [(20_000, None, 0.0005), (1 << 20, 0.15, 0.01)],
    ids=["chunk-size", "flush-interval"],
)
def test_sigkill_mid_recording(tmp_path: Path, chunk_size: int, flush_interval: float | None, sleep: float) -> None:
    path = tmp_path / "killed"
    code = CHILD.format(
        root=str(ROOT),
        tests=str(ROOT / "tests"),
        path=str(path),
        chunk_size=chunk_size,
        flush_interval=flush_interval,
        n=N,
        sleep=sleep,
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    reported: list[int] = []
    deadline = time.monotonic() + 60
    try:
        while len(reported) < 4 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            reported.append(int(line))
        time.sleep(0.02)  # kill somewhere inside the next chunk
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    reported += [int(x) for x in proc.stdout.read().split()]
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL and len(reported) >= 4, reported
    on_disk = reported[-1]  # blocks the child saw reach the file before it died

    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    # rewritten after every chunk: a bag whose counts are those of the chunks on disk (tests/unit/test_trust2_bag.py)
    assert meta["version"] == 9 and meta["relative_file_paths"] == ["killed_0.mcap"]
    assert meta["message_count"] >= on_disk
    with pytest.warns(BagWarning, match=r"killed_0\.mcap"):
        bag = open_bag(path)
    with bag:
        s = bag.read("/suspension/sensors")
    assert s.blocks >= on_disk  # every finished chunk is read
    idx = np.arange(s.blocks * N)
    np.testing.assert_array_equal(s.index, idx)  # no gap, nothing invented
    np.testing.assert_array_equal(s.fields["acc_seat"], value("acc_seat", idx))
