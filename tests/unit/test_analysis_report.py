"""Tests of analysis.figures and analysis.report (files are produced, self-contained, complete)."""

from __future__ import annotations

import base64
import re
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis import figures as F
from analysis import paper as P
from analysis import report as R
from analysis import sobol as so
from analysis import stats as S

NAMES = ["ks", "A", "B", "C", "cs", "ms", "mu", "kt"]


def _campaign(n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = np.array([P.TABLE3[k.lower()][0] for k in NAMES])
    hi = np.array([P.TABLE3[k.lower()][1] for k in NAMES])
    X = rng.uniform(lo, hi, size=(n, 8))
    U = (X - lo) / (hi - lo)
    W = rng.normal(size=(8, 5))
    return X, 1.0 + U @ W * 0.1 + 0.02 * rng.normal(size=(n, 5)) + 2.0


class NoFigures:
    """analysis.figures for a report whose figures are not looked at (they are in test_report_is_self_contained):
    every figure function returns nothing and its PNG is empty; the report's text, alt texts included, is whole."""

    def __getattr__(self, name: str):
        return lambda *args, **kwargs: b""


def _png_dpi(png: bytes) -> float:
    """The resolution [dots per inch] a PNG's pHYs chunk records (pixels per metre x 0.0254)."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    i = png.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", png[i + 4:i + 13])
    assert unit == 1 and ppm_x == ppm_y
    return ppm_x * 0.0254


def test_figures_write_png(tmp_path: Path) -> None:
    """The figures the report does not draw (those it draws are checked in its PNGs below)."""
    X, Y = _campaign()
    t = S.pcc(X, Y, NAMES, list(P.DEFAULT_OUTPUT_MAP.values()))
    paths = {
        "vs": F.pcc_vs_paper(t),
        "conv": F.convergence_plot(so.pcc_convergence(X, Y)),
    }
    for name, fig in paths.items():
        p = tmp_path / f"{name}.png"
        F.save(fig, p)
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert fig.dpi == F.DPI


@pytest.mark.slow
def test_report_is_self_contained(tmp_path: Path) -> None:
    X, Y = _campaign()
    outs = list(P.DEFAULT_OUTPUT_MAP.values())
    prob = so.make_problem(["x1", "x2", "x3"], [[-np.pi, np.pi]] * 3)
    sob = so.analyze(prob, so.ishigami(so.sample(prob, 256, seed=1)), seed=1, num_resamples=100)
    tt = np.linspace(0, 5, 500)
    out = R.build_report(tmp_path / "r.html", X, Y, NAMES, outs, campaign_text="name: test\nruns: 300\n",
                         seeds={"sampling": 0}, n_boot=100, time_history=(tt, {"zs": np.sin(tt)}), sobol=sob)
    text = out.read_text()
    assert "<img" in text and "src=\"http" not in text and "src='http" not in text
    pngs = [base64.b64decode(b) for b in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", text)]
    assert len(pngs) >= 6  # pcc bars, pair scatter, box plots, time history, PCC convergence, Sobol bars
    assert all(_png_dpi(png) == pytest.approx(F.DPI, abs=0.1) for png in pngs)
    for needle in ("Overall", "TYPO", "runs: 300", "git_revision", "SALib", "seed_sampling", "Kendall tau", "prcc",
                   "srrc", "Sobol indices"):
        assert needle in text, needle
    prov = R.provenance()
    assert prov["numpy"] == np.__version__


def test_write_tables(tmp_path: Path) -> None:
    X, Y = _campaign(100)
    a = R.analyse(X, Y, NAMES, list(P.DEFAULT_OUTPUT_MAP.values()), n_boot=50)
    files = R.write_tables(tmp_path, a.tables())
    assert (tmp_path / "pcc_long.csv").exists() and (tmp_path / "paper_compare.md").exists()
    assert len(files) == len(a.tables())
