"""A damaged bag's BagWarning reaches the user in one line, '<program>: warning: <message>', from every entry point
that reads bags (``python -m rig_sim.cli``, ``batch``, ``session`` and the nodes; the analysis CLI has its own
test): Python's default format added an internal file:line and the source line of ``warnings.warn``."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


def _bag_without_metadata(path: Path) -> Path:
    from bag_samples import SENSOR, block

    from rig_sim.bag import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/suspension/sensors", SENSOR)
        for b in range(3):
            w.write_message("/suspension/sensors", block(SENSOR, b * 100, 100), 10**9 + b)
    (path / "metadata.yaml").unlink()  # the reader warns and reads the .mcap file it finds
    return path


def test_rig_sim_cli_prints_a_bag_warning_in_one_line(tmp_path: Path) -> None:
    bag = _bag_without_metadata(tmp_path / "bag")
    res = subprocess.run([sys.executable, "-m", "rig_sim.cli", "bag", "info", str(bag)], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    warned = [ln for ln in res.stderr.splitlines() if "no metadata.yaml" in ln]
    assert res.returncode == 0 and len(warned) == 1, (res.returncode, res.stderr)
    assert warned[0].startswith("rig_sim: warning: ") and ".py:" not in res.stderr, res.stderr
    assert "warnings.warn" not in res.stderr and "BagWarning" not in res.stderr, res.stderr


def test_batch_prints_warnings_in_one_line(tmp_path: Path, monkeypatch) -> None:
    """``batch`` sets the one-line format before it reads anything (here: a 0.05 s step, no summary)."""
    from rig_sim.apps import batch
    from rig_sim.bag.errors import BagWarning

    monkeypatch.setattr(warnings, "formatwarning", warnings.formatwarning)  # restored after the test
    assert batch.main(["--set", "duration=0.05", "--set", "start_delay=0", "-o", str(tmp_path / "b"),
                       "--no-summary"]) == 0
    text = warnings.formatwarning(BagWarning("bag x: truncated MCAP file,\n  read to offset 9"), BagWarning,
                                  "/somewhere/rig_sim/bag/scan.py", 224, "warn(...)")
    assert text == "batch: warning: bag x: truncated MCAP file, read to offset 9\n", text
