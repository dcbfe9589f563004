"""Tests of analysis.paper: the reference paper's tables and the comparison with ours."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis import paper as P
from analysis import stats as S


def test_table4_overall_recomputation_finds_the_two_typos() -> None:
    chk = P.overall_check()
    assert chk.typos == ["b", "c"]
    rec = dict(zip(chk.names, chk.recomputed))
    assert abs(rec["b"] - 2.081) < 1e-9 and abs(rec["c"] - 0.9532) < 1e-9
    ok = [n for n in P.INPUTS if n not in ("b", "c")]
    for n in ok:
        assert abs(rec[n] - P.TABLE4_OVERALL_PRINTED[n]) < 5e-4
    assert chk.ranking_recomputed() == P.TABLE4_RANKING_PRINTED["Overall"]
    assert "TYPO" in chk.to_table().to_markdown()


def test_printed_rankings_follow_the_magnitudes() -> None:
    for i, o in enumerate(P.OUTPUTS):
        order = [P.INPUTS[j] for j in np.argsort(-P.TABLE4_ABS[i], kind="stable")]
        assert order == P.TABLE4_RANKING_PRINTED[o]


def test_tables_3_and_5() -> None:
    assert P.TABLE3["cs"] == (1350.0, 5500.0)
    assert np.allclose(P.TABLE5_ABS, P.TABLE5_ABS.T)
    assert P.TABLE5_ABS[P.INPUTS.index("kt"), P.INPUTS.index("a")] == 0.06024
    assert 1000 < P.table5_implied_n() < 1600
    assert len(P.table3().rows) == 8 and len(P.table5().rows) == 7


def _paper_like_table(sign: float = 1.0) -> S.CorrTable:
    r = sign * P.TABLE4_ABS
    names_in = ["ks", "A", "B", "C", "cs", "ms", "mu", "kt"]  # our spelling of the geometry inputs
    names_out = list(P.DEFAULT_OUTPUT_MAP.values())
    return S.CorrTable("pearson", names_in, names_out, r, r - 0.01, r + 0.01, np.zeros_like(r), 1000)


def test_compare_and_ranking_agreement_identical() -> None:
    t = _paper_like_table(-1.0)
    cmp = P.compare_pcc(t)
    assert len(cmp.rows) == 40 and all(row[-1] == "yes" for row in cmp.rows)
    ag = P.ranking_agreement(t)
    assert ag.names[-1] == "Overall"
    assert np.allclose(ag.tau, 1.0) and all(ag.top1) and np.allclose(ag.topk, 1.0)
    assert ag.ours_rank["Overall"] == P.overall_check().ranking_recomputed()


def test_ranking_agreement_reversed() -> None:
    t = _paper_like_table()
    t.r = 1.0 / (t.r + 1e-3)  # reverse the order
    ag = P.ranking_agreement(t)
    assert np.allclose(ag.tau[:-1], -1.0) and ag.tau[-1] < -0.5
    assert not any(ag.top1)
