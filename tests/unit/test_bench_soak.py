"""bench/bench_soak.py counts lost and duplicated samples from a bag, and judges RSS growth after the first minute.

The counting is checked on bags with a known defect (a block dropped, a block written twice), so a soak that
reports "0 lost, 0 duplicated" has been shown able to report anything else.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_soak.py"


@pytest.fixture(scope="module")
def soak():
    spec = importlib.util.spec_from_file_location("bench_soak", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_soak"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec

    spec = TestSpec(test_id="soak-count", duration=1.0, start_delay=0.1)
    return write_run_bag(run_test(spec, load_vehicle()), tmp_path_factory.mktemp("bags") / "good", 10**18, 50)


def _copy_with_defects(src: Path, dst: Path, drop: tuple[str, int], dup: tuple[str, int]) -> Path:
    """Copy ``src`` message by message, leaving out message ``drop[1]`` of topic ``drop[0]`` and writing message
    ``dup[1]`` of topic ``dup[0]`` twice."""
    from analysis.reader import open_bag
    from rig_sim.bag.writer import BagWriter

    seen: dict[str, int] = {}
    with open_bag(src) as bag, BagWriter(dst) as out:
        for name, info in bag.topics.items():
            out.add_topic(name, info.type)
        for topic, log_time, _pub, data in bag.raw_messages(list(bag.topics)):
            k = seen.get(topic, 0)
            seen[topic] = k + 1
            if (topic, k) == drop:
                continue
            out.write(topic, bytes(data), log_time)
            if (topic, k) == dup:
                out.write(topic, bytes(data), log_time)
    return dst


def test_a_complete_bag_counts_zero_lost_zero_duplicated(soak, good_bag):
    n, final, counts, start_ns = soak.count_samples(good_bag)
    assert n == 1001 and final == "finished" and start_ns == 10**18
    assert [c.topic for c in counts] == list(soak.BLOCK_TOPICS)
    for c in counts:
        assert (c.unique, c.lost, c.duplicated, c.messages) == (1001, 0, 0, 21), c


def test_a_dropped_and_a_doubled_block_are_counted(soak, good_bag, tmp_path):
    bad = _copy_with_defects(good_bag, tmp_path / "bad", drop=("/rig/actuator_state", 3),
                             dup=("/suspension/sensors", 5))
    _, _, counts, _ = soak.count_samples(bad)
    by = {c.topic: c for c in counts}
    assert (by["/rig/actuator_state"].lost, by["/rig/actuator_state"].duplicated) == (50, 0)
    assert (by["/suspension/sensors"].lost, by["/suspension/sensors"].duplicated) == (0, 50)
    assert (by["/suspension/state"].lost, by["/suspension/state"].duplicated) == (0, 0)


def test_rss_growth_is_judged_after_the_first_minute(soak):
    mib = 2**20
    # start-up growth in the first minute (DDS histories filling) does not count; a leak after it does
    flat = [soak.ProcSample(t, (100 + min(t, 55) / 5) * mib, 0.1 * t) for t in range(0, 1801, 10)]
    leak = [soak.ProcSample(t, (100 + t / 100) * mib, 0.1 * t) for t in range(0, 1801, 10)]
    f = soak.rss_figures("suspension", flat, t_test_start=0.0, baseline=soak.baseline_s(1800.0))
    assert f.baseline_t_s == 60 and f.growth == pytest.approx(0.0) and f.cpu_fraction == pytest.approx(0.1)
    g = soak.rss_figures("suspension", leak, t_test_start=0.0, baseline=soak.baseline_s(1800.0))
    assert g.growth == pytest.approx((118 - 100.6) / 100.6) and g.growth > soak.RSS_GROWTH_MAX
