"""A summary of a truncated bag (an unfinished recording) is made of what the bag holds, and says so: summary.json
and the page carry the reader's warning as a note (it used to exit 0 with no word of the truncation)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from analysis.summary import write as summary_write
from analysis.summary.write import write_summary
from rig_sim.bag import BagWarning
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.recording import write_run_bag
from rig_sim.rig.description import TestSpec


def _bag(tmp_path: Path, cut: bool) -> Path:
    spec = TestSpec(test_id="cut", profile="sine", amplitude=0.005, frequency=2.0, duration=3.0, model="corner")
    path = write_run_bag(run_test(spec, load_vehicle()), tmp_path / ("cut" if cut else "whole"), 10**18, 50)
    if cut:
        mcap = next(path.glob("*.mcap"))
        mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])
    return path


def test_truncated_bag_summary_notes_the_damage(tmp_path: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        page = write_summary(_bag(tmp_path, cut=True), tmp_path / "out")
    assert any(issubclass(w.category, BagWarning) for w in caught), "the reader's warning is still said"
    notes = json.loads((page.parent / "summary.json").read_text())["notes"]
    damaged = [n for n in notes if n.startswith("damaged bag")]
    assert damaged and "truncated" in damaged[0].lower(), notes
    assert "damaged bag" in page.read_text()


def test_whole_bag_has_no_damage_note(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the notes are checked here; the figures of a whole bag are drawn in test_summary.py
    monkeypatch.setattr(summary_write, "all_figures", lambda s: {})
    page = write_summary(_bag(tmp_path, cut=False), tmp_path / "out")
    notes = json.loads((page.parent / "summary.json").read_text())["notes"]
    assert not any(n.startswith("damaged bag") for n in notes), notes
