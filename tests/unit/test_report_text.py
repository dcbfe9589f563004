"""The campaign report's text: runs = designs x roads, p-values below float precision, no Python reprs, no "-0",
Sobol S2 with its CIs, and the live test's link kept when the report is rerun."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_analysis_report import NAMES, NoFigures, _campaign

from analysis import paper as P
from analysis import report as R
from analysis import sobol as SB
from analysis import stats as S
from analysis.campaign_report import _live_summary_link
from analysis.page import no_negative_zero, p_value


def test_p_values_below_float_precision_and_no_negative_zero() -> None:
    # r = 0.999 over 5000 runs: p = 2 t.sf(~1600, 4998) underflows to exactly 0.0
    p = float(S._t_pvalue(np.array([0.999]), 4998)[0])
    assert p == 0.0 and p_value(p) == "< 1e-300" and p_value(3.2e-7) == "3.2e-07"
    t = S.Table(["output", "input", "PCC", "p_value"], [["y", "x", -0.0001, p], ["y", "z", 0.5, 0.0123]])
    html, md = t.to_html(".3f"), t.to_markdown(".3f")
    for text in (html, md):
        assert "&lt; 1e-300" in text or "< 1e-300" in text
        assert "0.0123" in text and "-0.000" not in text and ">0.000<" in html
    assert [no_negative_zero(x) for x in ("-0", "-0.000", "-0e+00", "-0.010", "-1")] == ["0", "0.000", "0e+00",
                                                                                        "-0.010", "-1"]


@pytest.fixture
def no_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """The report's text is checked here, its figures in test_analysis_report."""
    monkeypatch.setattr(R, "F", NoFigures())


def test_header_counts_designs_times_roads(tmp_path: Path, no_figures: None) -> None:
    X, Y = _campaign(120)
    out = R.build_report(tmp_path / "r.html", X, Y, NAMES, list(P.DEFAULT_OUTPUT_MAP.values()), n_boot=50,
                         roads=5)
    text = out.read_text()
    assert "120 designs × 5 roads = 600 runs (the single-road tables use the 120 runs of road 1)" in text


def test_sobol_section_has_no_python_repr_and_s2_with_cis(tmp_path: Path, no_figures: None) -> None:
    prob = SB.make_problem(["a", "b", "c"], [[0, 1]] * 3)

    def f(x: np.ndarray) -> np.ndarray:  # a*b interaction: S2(a, b) > 0, c inert
        return x[:, 0] + x[:, 1] + 4 * x[:, 0] * x[:, 1] + 0.0 * x[:, 2]

    X2 = SB.sample(prob, 256, seed=1, calc_second_order=True)
    res = SB.analyze(prob, f(X2), seed=1, names_out=["y"], calc_second_order=True, num_resamples=100)
    conv = SB.convergence(prob, f(SB.sample(prob, 64, seed=1)), [8, 16, 32, 64], seed=1, names_out=["y"],
                          num_resamples=50)
    X, Y = _campaign(60)
    text = R.build_report(tmp_path / "s.html", X, Y, NAMES, list(P.DEFAULT_OUTPUT_MAP.values()), n_boot=30,
                          sobol=res, sobol_conv=conv).read_text()
    assert "{'" not in text and "None" not in text
    assert re.search(r"N from which every S1/ST CI half-width stays ≤ 0.05: y: (\d+|not reached by N = 64)\.", text)
    s2 = res.s2_table()
    ab = next(r for r in s2.rows if r[1:3] == ["a", "b"])
    bc = next(r for r in s2.rows if r[1:3] == ["b", "c"])
    assert ab[3] > 0.05 > abs(bc[3]) and ab[4] > 0  # the a-b interaction, with a CI
    assert "Second-order Sobol indices" in text and "S2_ci95_half" in text


def test_live_summary_link_is_kept_when_the_report_is_rerun(tmp_path: Path) -> None:
    live = tmp_path / "session" / "s_summary" / "summary.html"
    live.parent.mkdir(parents=True)
    live.write_text("<html></html>")
    rep = tmp_path / "campaign" / "report"
    assert _live_summary_link(rep, live) == str(live)
    assert _live_summary_link(rep, None) == str(live.resolve())  # rerun without --link-summary
    live.unlink()
    assert _live_summary_link(rep, None) is None  # a summary since deleted is not linked
