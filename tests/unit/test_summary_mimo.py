"""MIMO transmissibility of the one-test summary: four independently driven posts (a drive file of uncorrelated
band-limited noise), the four-input H1 checked against the body's geometry; a road (rear posts replaying the
front ones) gets none."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from analysis.summary import figures as summary_figures
from analysis.summary import summarize
from analysis.summary import write as summary_write
from analysis.summary.write import save_summary
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.recording import write_run_bag
from rig_sim.rig.description import TestSpec, apply_overrides, load_test


@pytest.fixture(scope="module")
def mimo_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("mimo")
    fs, duration = 1000.0, 60.0
    t = np.arange(0.0, duration + 1e-9, 1 / fs)
    rng = np.random.default_rng(3)
    b, a = signal.butter(2, [0.3 / (fs / 2), 25 / (fs / 2)], "band")
    z = np.vstack([signal.lfilter(b, a, rng.standard_normal(t.size)) for _ in range(4)])
    z *= 0.002 / z.std(axis=1, keepdims=True) * np.minimum(t, 1.0)  # 2 mm RMS, faded in from rest
    np.savetxt(d / "drive.csv", np.column_stack([t, z.T]), delimiter=",", header="t,fl,fr,rl,rr", comments="")
    spec = TestSpec(profile="drive_file", drive_file=str(d / "drive.csv"), duration=duration, start_delay=0.0)
    return write_run_bag(run_test(spec, load_vehicle(None)), d / "bag", start_ns=1_700_000_000_000_000_000)


@pytest.mark.slow  # a 60 s full-vehicle run and its summary
def test_four_independent_posts_give_the_body_its_share_from_each(mimo_bag: Path, tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    s = summarize(mimo_bag)
    m = s.arrays["mimo"]
    assert m is not None and m["pair_coherence"] < 0.3 and m["posts"] == ["FL", "FR", "RL", "RR"]
    low = m["valid"] & (m["f"] > 0.3) & (m["f"] < 0.8)
    assert low.sum() >= 3
    H = m["H"][low, m["outputs"].index("acc_cg"), :]  # (bins, posts) of the CG
    # below the body modes the CG follows the four posts: their FRFs add up to the heave transmissibility
    # (1.1-1.4 there, as the heave sweep's) and the front posts carry about the CG's static share of the
    # wheelbase, 0.63 (a little more towards the 1.21 Hz mode, in which the front end moves most)
    total = np.abs(H.sum(axis=1))
    assert np.all((total > 1.05) & (total < 1.5)), total
    v = load_vehicle(None)
    front_share = np.abs(H[:, :2].sum(axis=1)) / total
    assert np.allclose(front_share, 1 - v.cg_x / v.wheelbase, atol=0.08), front_share
    rows = {(r["output"], r["post"]): r for r in s.mimo}
    assert len(rows) == 8 and all(np.isfinite(r["peak"]) for r in rows.values())
    # the page with its MIMO figure only: the other figures of a summary page are drawn in test_summary.py
    monkeypatch.setattr(summary_write, "all_figures", lambda s: {"mimo": summary_figures.mimo_figure(s)})
    text = save_summary(s, tmp_path / "out").read_text()
    assert "MIMO transmissibility" in text and (tmp_path / "out" / "mimo.png").exists()


def test_a_road_has_no_mimo_estimate(tmp_path: Path) -> None:
    spec = apply_overrides(load_test(config_dir() / "tests" / "iso_road.yaml"), ["duration=8"])
    bag = write_run_bag(run_test(spec, load_vehicle(None)), tmp_path / "road", start_ns=1_700_000_000_000_000_000)
    s = summarize(bag)
    assert s.arrays["mimo"] is None and s.mimo == []  # each rear post replays its front post: not independent
