"""A damaged bag's BagWarning reaches the user in one line, '<program>: warning: <message>', from every entry point
that reads bags (``python -m rig_sim.cli``, ``batch``, ``session`` and the nodes; the analysis CLI has its own
test): Python's default format added an internal file:line and the source line of ``warnings.warn``."""

from __future__ import annotations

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


def _not_set(*args: object, **kwargs: object) -> str:
    """A warnings.formatwarning no entry point sets: what an earlier test of this process may have left is
    replaced, so the entry point under test must set the one-line format itself."""
    return "format not set by the entry point\n"


def test_rig_sim_cli_prints_a_bag_warning_in_one_line(tmp_path: Path, monkeypatch, capsys) -> None:
    """``python -m rig_sim.cli`` (its main, in this process: the module's own process is test_cli_errors') warns
    once and sets the one-line format before it reads the bag."""
    from rig_sim.apps import cli
    from rig_sim.bag.errors import BagWarning

    bag = _bag_without_metadata(tmp_path / "bag")
    monkeypatch.setattr(warnings, "formatwarning", _not_set)  # main must set its own; restored after the test
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cli.main(["bag", "info", str(bag)]) == 0
    warned = [w for w in caught if "no metadata.yaml" in str(w.message)]
    assert len(warned) == 1 and issubclass(warned[0].category, BagWarning), [str(w.message) for w in caught]
    w = warned[0]
    text = warnings.formatwarning(w.message, w.category, w.filename, w.lineno, "warnings.warn(...)")
    assert text.startswith("rig_sim: warning: ") and text.count("\n") == 1, text
    assert ".py:" not in text and "warnings.warn" not in text and "BagWarning" not in text, text
    assert "Files:" in capsys.readouterr().out


def test_batch_prints_warnings_in_one_line(tmp_path: Path, monkeypatch) -> None:
    """``batch`` sets the one-line format before it reads anything (here: a 0.05 s step, no summary)."""
    from rig_sim.apps import batch
    from rig_sim.bag.errors import BagWarning

    monkeypatch.setattr(warnings, "formatwarning", _not_set)  # main must set its own; restored after the test
    assert batch.main(["--set", "duration=0.05", "--set", "start_delay=0", "-o", str(tmp_path / "b"),
                       "--no-summary"]) == 0
    text = warnings.formatwarning(BagWarning("bag x: truncated MCAP file,\n  read to offset 9"), BagWarning,
                                  "/somewhere/rig_sim/bag/scan.py", 224, "warn(...)")
    assert text == "batch: warning: bag x: truncated MCAP file, read to offset 9\n", text
