"""bench/bench_live.py: its clocks start at the rig's test start stamp (a listener that discovers the rig late
must not start its RTF clock at the first message it receives: the backlog burst would show RTF > 1 and a long
p99), and a run in which the listener receives no ActuatorState reports NaN figures and why instead of crashing."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_live.py"
MS = 1_000_000


@pytest.fixture
def bench_live(ros_domain):
    """The benchmark module, imported once this test's private ROS_DOMAIN_ID is set."""
    spec = importlib.util.spec_from_file_location("bench_live", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _blocks(n: int, block: int, start_ns: int, lag_ms: float, late_until_ms: float = 0.0):
    """(first, count, receive ns) of every block: received ``lag_ms`` after its last sample is due, but not before
    ``late_until_ms`` after the start (a listener that discovered the rig only then gets the backlog at once)."""
    out = []
    for first in range(0, n, block):
        count = min(block, n - first)
        due = start_ns + (first + count - 1) * MS
        out.append((first, count, max(due + int(lag_ms * MS), start_ns + int(late_until_ms * MS))))
    return out


def test_rtf_and_latency_clock_from_the_start_stamp_not_the_first_message(bench_live):
    start, n = 1_700_000_000 * 10**9, 10_001  # a 10 s test at 1 kHz
    act = _blocks(n, 50, start, lag_ms=2.0, late_until_ms=2000.0)  # discovery 2 s late: the first 2 s in a burst
    sens = _blocks(n, 50, start, lag_ms=12.0, late_until_ms=2000.0)
    fig = bench_live.live_figures(start, n, MS, act, sens)
    # the rig ran in real time: 10 s of samples, the last one received 2 ms after it was due
    assert fig["wall_s"] == pytest.approx(10.002, abs=1e-9)
    assert fig["rtf"] == pytest.approx(10.0 / 10.002, rel=1e-9)
    first_rx = act[0][2]
    former_rtf = 10.0 / ((act[-1][2] - first_rx) / 1e9)  # clock started at the first message received
    assert former_rtf > 1.2, "the scenario must be one that fooled the former clock"
    # the late discovery is reported as such, the steady latency is that of the blocks
    assert fig["first_block_delay_ms"] == pytest.approx(2000.0 - 49.0)
    assert fig["latency_p50_ms"] == pytest.approx(12.0)
    assert fig["lost"] == 0 and fig["received"] == n


def test_no_actuator_state_gives_nan_figures_not_an_exception(bench_live):
    n = 2001
    for start in (None, 1_700_000_000 * 10**9):
        fig = bench_live.live_figures(start, n, MS, [], [])
        assert fig["lost"] == n and fig["received"] == 0 and fig["actuator_received"] == 0
        assert all(math.isnan(fig[k]) for k in ("rtf", "wall_s", "latency_p99_ms", "dds_p99_ms"))


@pytest.mark.dds
def test_run_without_any_actuator_state_reports_why(bench_live, tmp_path):
    """The rig refuses the test (start_delay >= duration): formerly ``UnboundLocalError: cpu_listener0`` after
    waiting 60 + 20 d seconds; now the reason, at once."""
    res = bench_live.run(2.0, 1.0, 50, False, tmp_path, rig_params={"start_delay": 3.0}, start_timeout=60.0)
    assert "start_delay" in res["error"], res
    assert res["lost"] == res["expected"] == 2001 and res["received"] == 0
    assert math.isnan(res["rtf"]) and math.isnan(res["latency_p99_ms"])


@pytest.mark.dds
def test_short_real_time_run_measures_from_the_start_stamp(bench_live, tmp_path):
    res = bench_live.run(3.0, 1.0, 50, False, tmp_path, start_timeout=60.0)
    assert res["error"] == "", res
    assert res["status"] == "finished" and res["lost"] == 0
    # the test started once the listener was matched: the first block arrives about when it is due,
    # and 3 s of real-time test take 3 s from the start stamp
    assert res["first_block_delay_ms"] < 500.0, res
    assert 2.95 < res["wall_s"] < 3.6 and 0.85 < res["rtf"] <= 1.01, res
