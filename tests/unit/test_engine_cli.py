"""CLI: modes and an offline run to CSV + PNG, overrides, and clean errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from rig_sim.apps.cli import main
from rig_sim.paths import config_dir


def test_modes_json(capsys):
    assert main(["modes", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    fn = [m["fn_hz"] for m in table["corner"]]
    assert len(fn) == 2 and 0.5 < fn[0] < 3.0 and 8.0 < fn[1] < 25.0  # body and wheel-hop modes
    assert len(table["full_vehicle"]) == 7


def test_run_writes_csv_and_png(tmp_path, capsys):
    test = str(config_dir() / "tests" / "step.yaml")
    rc = main(["run", "--test", test, "--set", "duration=1.5", "--set", "model=corner", "--set",
               "servo_bandwidth=40", "-o", str(tmp_path), "--json", "--no-summary"])  # the summary page: README test
    assert rc == 0
    assert not (tmp_path / "step_bag").exists() and not (tmp_path / "step_summary").exists()
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "finished" and out["samples"] == 1501
    assert out["step"]["peak_theta_rad"] > 0 and out["step"]["command_final_m"] == pytest.approx(0.0125)
    with open(tmp_path / "step.csv") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == "t_s" and "acc_cg_m_s2" in header and "fl_theta_rad" in header
    assert data.shape == (1501, len(header))
    z = data[:, header.index("post_fl_command_displacement_m")]
    assert z[-1] == pytest.approx(0.0125)
    assert (tmp_path / "step.png").stat().st_size > 10_000


def test_run_fault_exit_code_and_bad_set(tmp_path, capsys):
    test = str(config_dir() / "tests" / "sine.yaml")
    breach = ["run", "--test", test, "--set", "velocity_limit=0.01", "--set", "duration=1.0", "-o", str(tmp_path),
              "--no-summary"]  # exit codes are checked here; the summary after cli run: test_readme_commands
    # the pre-flight refuses it before anything moves (exit 2, nothing written) ...
    assert main(breach) == 2
    err = capsys.readouterr().err
    assert "post FL: velocity" in err and "refused" in err and not any(tmp_path.iterdir())
    # ... and run into the limit on purpose, the rig faults where the pre-flight said: exit 3
    assert main([*breach, "--run-into-limits"]) == 3
    assert "post FL: velocity" in capsys.readouterr().out
    assert main(["run", "--test", test, "--set", "nonsense=1", "-o", str(tmp_path)]) == 2
    assert "nonsense" in capsys.readouterr().err
    assert main(["run", "--test", test, "--set", "duration=-1", "-o", str(tmp_path)]) == 2
