"""rig_sim.nodes.timing.BlockTimes: the per-block stage marks a live node keeps (bounded ring), their summary in
microseconds and the CSV the live benchmark joins into the chain's timeline."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.nodes.timing import TIMELINE_VARIABLE, BlockTimes, read_timeline

US = 1_000  # ns


def _record(times: BlockTimes, n: int, spent_us: tuple[int, int]) -> None:
    """n blocks of 50 samples, 1 ms apart; stage a takes spent_us[0] us, stage b spent_us[1] us."""
    for k in range(n):
        t0 = 10**18 + k * 50_000 * US
        times.record(50 * k, (t0, t0 + spent_us[0] * US, t0 + (spent_us[0] + spent_us[1]) * US))


def test_summary_gives_each_stage_its_time_in_microseconds():
    times = BlockTimes(("received", "integrated", "published"))
    _record(times, 100, (300, 40))
    text = times.summary()
    assert "over 100 blocks" in text
    assert "integrated 300/300/300" in text and "published 40/40/40" in text
    assert "received to published 340/340/340" in text


def test_the_ring_keeps_the_last_blocks_in_order_and_memory_bounded():
    times = BlockTimes(("a", "b", "c"), capacity=8)
    _record(times, 20, (5, 0))
    rows = times.rows()
    assert rows.shape == (8, 4)
    assert list(rows[:, 0]) == [50 * k for k in range(12, 20)]  # the last 8 blocks, oldest first
    assert times._rows.shape == (8, 4)  # no growth however many blocks
    times.reset()
    assert times.rows().shape == (0, 4) and times.summary() == ""


def test_dump_writes_the_csv_only_when_asked_and_it_reads_back(tmp_path):
    times = BlockTimes(("due", "begun", "published"))
    _record(times, 3, (1200, 80))
    assert times.dump("rig", environ={}) is None
    path = times.dump("rig", environ={TIMELINE_VARIABLE: str(tmp_path / "tl")})
    assert path == tmp_path / "tl" / "rig.csv"
    cols = read_timeline(path)
    assert list(cols) == ["first_index", "due", "begun", "published"]
    np.testing.assert_array_equal(cols["first_index"], [0, 50, 100])
    assert (cols["begun"] - cols["due"]).tolist() == [1200 * US] * 3
    empty = BlockTimes(("due", "begun")).dump("none", environ={TIMELINE_VARIABLE: str(tmp_path)})
    assert read_timeline(empty)["due"].size == 0


def test_marks_must_match_the_stages():
    times = BlockTimes(("a", "b"))
    with pytest.raises(ValueError):
        times.record(0, (1, 2, 3))
