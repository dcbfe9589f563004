"""Campaign inputs that are wrong give one clear line and exit code 2, never a traceback:
an empty campaign file, an output path that is a file or cannot be written, a report with fewer than 4 runs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from analysis.campaign import CampaignError, load_campaign
from analysis.cli import main

ROOT = Path(__file__).resolve().parents[2]
TABLE3_YAML = ROOT / "config" / "campaigns" / "paper_table3.yaml"


def _one_line_error(capsys, rc: int, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


@pytest.mark.parametrize("text", ["", "# only a comment\n", "---\n"])
def test_empty_campaign_file_refused(tmp_path: Path, capsys, text: str) -> None:
    p = tmp_path / "empty.yaml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(CampaignError, match="empty"):
        load_campaign(p)
    rc = main(["campaign", str(p), "-o", str(tmp_path / "out"), "--quiet"])
    _one_line_error(capsys, rc, "empty.yaml", "empty")
    assert not (tmp_path / "out").exists()  # nothing ran


def test_bad_campaign_files(tmp_path: Path, capsys) -> None:
    cases = {"list.yaml": "- 1\n- 2\n", "yaml.yaml": "n: [1, 2\n", "tag.yaml": "n: !!python/object:os.system x\n",
             "key.yaml": "extends: " + str(TABLE3_YAML) + "\nnn: 3\n",
             "act.yaml": "extends: " + str(TABLE3_YAML) + "\ntest: {actuator: hydraulic}\n",
             "keep.yaml": "extends: " + str(TABLE3_YAML) + "\nbag: {keep_bags: -1}\n"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
        rc = main(["campaign", str(tmp_path / name), "-o", str(tmp_path / f"o_{name}"), "--quiet"])
        _one_line_error(capsys, rc, name)
    rc = main(["campaign", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "o"), "--quiet"])
    _one_line_error(capsys, rc, "missing.yaml")


def test_output_path_is_a_file(tmp_path: Path, capsys) -> None:
    f = tmp_path / "a_file"
    f.write_text("x", encoding="utf-8")
    rc = main(["campaign", str(TABLE3_YAML), "-o", str(f), "--n", "4", "--roads", "1", "--quiet"])
    _one_line_error(capsys, rc, "a_file", "is a file")
    rc = main(["campaign", str(TABLE3_YAML), "-o", str(f / "below"), "--n", "4", "--roads", "1", "--quiet"])
    _one_line_error(capsys, rc, "below", "cannot write")


def _read_only_dir(tmp_path: Path) -> Path:
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        (d / "probe").write_text("")
    except OSError:
        return d
    (d / "probe").unlink()  # root ignores the mode bits: use a place the kernel refuses to anyone
    alt = Path("/sys/rig_sim_campaign_probe")
    try:
        alt.mkdir()
    except OSError:
        return alt
    alt.rmdir()
    pytest.skip("no read-only place to write to on this machine")


def test_output_path_read_only(tmp_path: Path, capsys) -> None:
    ro = _read_only_dir(tmp_path)
    try:
        rc = main(["campaign", str(TABLE3_YAML), "-o", str(ro / "camp"), "--n", "4", "--roads", "1", "--quiet"])
        _one_line_error(capsys, rc, "camp", "cannot write")
    finally:
        if ro.parent == tmp_path:
            os.chmod(ro, 0o755)


def test_report_with_fewer_than_4_runs(tmp_path: Path, capsys) -> None:
    from analysis.campaign import Campaign, collect_metrics, run_campaign

    c = load_campaign(TABLE3_YAML, n=3, seed=1)
    doc = c.to_dict()
    doc["roads"] = 1
    doc["test"] = {**doc["test"], "duration": 1.0}
    doc["analysis"]["transient"] = 0.5
    c = Campaign.from_dict(doc, "tiny", TABLE3_YAML.parent)
    d = tmp_path / "tiny"
    run_campaign(c, d, workers=0, progress=False)
    collect_metrics(d, workers=0, progress=False)
    rc = main(["report", str(d)])
    _one_line_error(capsys, rc, "3", "at least")
    rc = main(["report", str(tmp_path / "nothing_here")])
    _one_line_error(capsys, rc, "metrics.csv")
