"""Entry points without DDS: size checks before allocation, argument ranges, paths that
cannot be read or written, and messages that name the user's flags -- one line, exit 2, no traceback."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from analysis.cli import main as analysis_main
from rig_sim import memory
from rig_sim.apps.batch import main as batch_main

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = str(ROOT / "config" / "campaigns" / "paper_table3.yaml")


def one_line(capsys: pytest.CaptureFixture, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


def test_campaign_size_is_checked_before_the_design_is_made(tmp_path: Path, capsys) -> None:
    """Item 8: --n 1000000000 tried 15-60 GiB and raised MemoryError."""
    out = tmp_path / "c"
    assert analysis_main(["campaign", CAMPAIGN, "-o", str(out), "--n", "1000000000", "--quiet"]) == 2
    one_line(capsys, "--n=1000000000", "this machine's memory", "GB")
    assert not out.exists()


def test_batch_size_is_checked_before_the_run(tmp_path: Path, capsys) -> None:
    """Item 8: duration=40000 passed the samples guard and needed tens of GB."""
    out = tmp_path / "b"
    assert batch_main(["--set", "duration=40000", "-o", str(out), "--no-summary"]) == 2
    err = one_line(capsys, "duration=40000", "this machine's memory", "4e+07 samples")
    total, _ = memory.machine_bytes()
    assert memory.gb(total) in err and not out.exists()


@pytest.mark.parametrize(("argv", "flag"), [
    (["campaign", CAMPAIGN, "-o", "x", "--workers", "-2"], "--workers"),
    (["campaign", CAMPAIGN, "-o", "x", "--limit", "-1"], "--limit"),
    (["campaign", CAMPAIGN, "-o", "x", "--n", "0"], "--n"),
    (["report", "x", "--n-boot", "0"], "--n-boot"),
    (["report", "x", "--n-boot", "-3"], "--n-boot"),
])
def test_counts_are_validated(argv: list[str], flag: str, capsys) -> None:
    """Items 7, 11: --n-boot 0 raised a traceback, --limit -1 did nothing and exited 0, --workers -2 raised."""
    with pytest.raises(SystemExit) as exc:
        analysis_main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and "is invalid: allowed an integer >=" in err and "Traceback" not in err


def test_an_unanswering_scheduler_is_one_line(tmp_path: Path, capsys) -> None:
    """Item 10: --scheduler tcp://127.0.0.1:1 raised an OSError after 30 s."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, not listening: nobody answers
        rc = analysis_main(["campaign", CAMPAIGN, "-o", str(tmp_path / "c"), "--n", "10",
                            "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"])
    assert rc == 2
    one_line(capsys, f"--scheduler tcp://127.0.0.1:{port}", "no Dask scheduler answers")


def test_a_symlink_loop_is_one_line(tmp_path: Path, capsys) -> None:
    """Item 9: a symlink loop (ELOOP) in a bag folder raised a traceback in summary / unblock."""
    loop = tmp_path / "loop"
    os.symlink(loop, loop)
    assert analysis_main(["summary", str(loop)]) == 2
    one_line(capsys)
    assert analysis_main(["unblock", str(loop), str(tmp_path / "out")]) == 2
    one_line(capsys)


def test_an_existing_output_names_the_flag(tmp_path: Path, capsys) -> None:
    """Item 12: 'pass overwrite=True' named the internal argument; exit 1 for bad input."""
    (tmp_path / "out").mkdir()
    (tmp_path / "src").mkdir()
    assert analysis_main(["unblock", str(tmp_path / "src"), str(tmp_path / "out")]) == 2
    err = one_line(capsys)
    assert "overwrite=True" not in err


def test_a_report_of_too_few_runs_is_one_line(tmp_path: Path, capsys) -> None:
    """Item 7: a report of exactly 4 finished runs passed the guard (>= 4) and pcc_convergence (>= 5) raised."""
    from analysis.campaign import Campaign, collect_metrics, load_campaign, run_campaign

    doc = load_campaign(CAMPAIGN, n=4, seed=1).to_dict()
    doc["roads"] = 1
    doc["test"] = {**doc["test"], "duration": 1.0}
    doc["analysis"]["transient"] = 0.5
    c = Campaign.from_dict(doc, "four", Path(CAMPAIGN).parent)
    d = tmp_path / "four"
    run_campaign(c, d, workers=0, progress=False)
    collect_metrics(d, workers=0, progress=False)
    capsys.readouterr()
    assert analysis_main(["report", str(d)]) == 2
    one_line(capsys, "4 finished runs", "needs at least")


def test_bag_warnings_are_one_line_without_internals(tmp_path: Path) -> None:
    """Item 12: BagWarnings came with an internal file:line and the source line."""
    import subprocess
    import sys

    sys.path.insert(0, str(ROOT / "tests"))
    from bag_samples import SENSOR, block

    from rig_sim.bag import BagWriter

    bag = tmp_path / "cut"
    with BagWriter(bag, chunk_size=20_000) as w:
        w.add_topic("/suspension/sensors", SENSOR)
        for b in range(40):
            w.write_message("/suspension/sensors", block(SENSOR, b * 100, 100), 10**9 + b)
    mcap = bag / "cut_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])  # an unfinished recording
    res = subprocess.run([sys.executable, "-m", "analysis", "summary", str(bag), "-o", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    warned = [ln for ln in res.stderr.splitlines() if "truncated MCAP file" in ln]
    assert warned and all(ln.startswith("analysis: warning: ") for ln in warned), res.stderr
    assert ".py:" not in res.stderr and "Traceback" not in res.stderr, res.stderr
