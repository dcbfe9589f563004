"""``validate --quick``: the whole comparison in its short mode, its report and its one-line input errors."""

import json

import pytest

from rig_sim.apps.cli import main as cli_main


@pytest.mark.slow  # ~10 s on a loaded 2-core machine: it runs every comparison of docs/validation.md once
def test_validate_quick_writes_the_report_and_its_checks_hold(tmp_path) -> None:
    assert cli_main(["validate", "--quick", "-o", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "validation.json").read_text())
    assert max(max(r.values()) for r in res["setup_check"].values()) <= 1e-6  # item (1)
    assert max(res["road_c"]["closure_max_m"].values()) <= 1e-6  # the loop's gap
    modes = res["linkage"]["modes"]
    last = modes["+ no caster (planar)"]  # every 2-DOF assumption switched on: the 2-DOF's modes
    for k, v in modes["2-DOF"].items():
        assert last[k] == pytest.approx(v, rel=1e-3), k
    assert modes["Macpherson twin"]["f_body"] > 1.05 * modes["2-DOF"]["f_body"]  # the linkage differs
    for name in ("report.md", "kinematics.png", "step_acc.png", "road_c.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert "PCC" in (tmp_path / "report.md").read_text()


def test_validate_bad_input_is_one_line_exit_2(tmp_path, capsys) -> None:
    assert cli_main(["validate", "--quick", "--n", "3", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --n") and "\n" not in err


def test_liftoff_counts_the_share_and_the_longest_interval_without_load() -> None:
    import numpy as np

    from rig_sim.multibody.compare import liftoff

    load = np.array([5.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 1.0, -2.0, 4.0])
    window = np.ones(10, dtype=bool)
    window[-1] = False
    got = liftoff(load, 0.001, window)
    assert got["share"] == pytest.approx(6 / 9) and got["longest_s"] == pytest.approx(0.003)
    assert liftoff(np.ones(5), 0.001, np.ones(5, dtype=bool)) == {"share": 0.0, "longest_s": 0.0}
