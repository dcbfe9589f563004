"""The reference paper's sensitivity results, as data, and comparison of ours with them.

Shojaeefard, Khalkhali, Yarmohammadisatri (2017), "An efficient sensitivity analysis method for modified geometry of
Macpherson suspension based on Pearson correlation coefficient", Vehicle System Dynamics 55(6), Section 4:
Table 3 (input ranges, uniform), Table 4 (PCC per output and input, Overall row, importance rankings), Table 5
(input-input correlation matrix).

Source caveat: the only text available is a PDF-to-text extraction that lost every minus sign and Greek letter.
The magnitudes below are therefore what is legible; the *sign* of every Table 4 / Table 5 entry is unknown (stored
as NaN in :data:`TABLE4_SIGN`), and comparisons are made on |PCC|. Output names lost their Greek letters:
"acc." (row 2) is the control-arm angular acceleration (theta double dot) and the unlabelled row 3 is the
control-arm angle theta (the text's "roll angle").

Table 4's printed Overall row is the sum of |PCC| over the five outputs (the text says so). Recomputing it from the
table's own columns reproduces six of eight entries to the printed 3 decimals; two are typos:
``b`` is printed 0.95 but its column sums to 2.081, and ``c`` is printed 0.775 but its column sums to 0.953
(0.775 is kt's value, and 0.95 is c's sum -- the two entries look shifted). See :func:`overall_check`.
The printed Overall ranking equals the ranking by the recomputed sums (the printed sums would instead tie c and
kt at 0.775 and put b barely above c's true sum), so the rankings were made from the correct sums and only the
printed Overall row is wrong.

Table 5: the largest off-diagonal |r| is 0.06 (kt-a, c-ks), which the text calls "strong". For independent
uniform sampling the sample correlation of n runs has standard deviation ~ 1/sqrt(n); the 28 printed values have an
RMS of 0.028, i.e. they are what independent sampling with n ~ 1300 runs (moment estimate) produces
(:func:`table5_implied_n`) -- sampling noise, not a property of the suspension.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from .stats import CorrTable, Table

__all__ = [
    "DEFAULT_OUTPUT_MAP",
    "INPUTS",
    "OUTPUTS",
    "OUTPUT_LABELS",
    "TABLE3",
    "TABLE3_UNITS",
    "TABLE4_ABS",
    "TABLE4_OVERALL_PRINTED",
    "TABLE4_RANKING_PRINTED",
    "TABLE4_SIGN",
    "TABLE5_ABS",
    "OverallCheck",
    "RankingAgreement",
    "compare_pcc",
    "compare_roads",
    "folded_ci",
    "overall_check",
    "paper_input_order",
    "paper_output_columns",
    "paper_pairs",
    "paper_ranking",
    "ranking_agreement",
    "resolve_names",
    "table3",
    "table4",
    "table5",
    "table5_implied_n",
]

#: Paper input order in Table 4 (column order).
INPUTS: tuple[str, ...] = ("ks", "a", "b", "c", "cs", "ms", "mu", "kt")
#: Paper outputs in Table 4 (row order).
OUTPUTS: tuple[str, ...] = ("acc_zs", "acc_theta", "theta", "d", "V")
OUTPUT_LABELS: dict[str, str] = {
    "acc_zs": "sprung-mass acceleration",
    "acc_theta": "control-arm angular acceleration",
    "theta": "control-arm angle",
    "d": "relative displacement",
    "V": "relative velocity",
}

#: Table 3: uniform ranges (min, max). Units as in Table 1 (SI): N/m, N s/m, kg, kg, m, m, m, N/m.
TABLE3: dict[str, tuple[float, float]] = {
    "ks": (25_000.0, 35_000.0),
    "cs": (1350.0, 5500.0),
    "ms": (300.0, 350.0),
    "mu": (20.0, 25.0),
    "a": (0.6, 0.7),
    "b": (0.27, 0.37),
    "c": (0.3, 0.4),
    "kt": (1.9e5, 2.3e5),
}
TABLE3_UNITS: dict[str, str] = {"ks": "N/m", "cs": "N s/m", "ms": "kg", "mu": "kg", "a": "m", "b": "m", "c": "m",
                                "kt": "N/m"}

#: Table 4 |PCC| as legible (rows OUTPUTS, columns INPUTS). Entry (acc_theta, c) is printed "0.0112" (4 decimals,
#: unlike its neighbours); it is consistent with the printed ranking (c second to last for acc_theta) so kept as is.
TABLE4_ABS: np.ndarray = np.array([
    [0.040, 0.002, 0.373, 0.394, 0.716, 0.296, 0.011, 0.256],   # acc_zs
    [0.032, 0.006, 0.443, 0.0112, 0.827, 0.016, 0.165, 0.237],  # acc_theta
    [0.060, 0.07, 0.451, 0.078, 0.808, 0.110, 0.074, 0.118],    # theta
    [0.132, 0.090, 0.404, 0.144, 0.836, 0.038, 0.024, 0.014],   # d
    [0.003, 0.005, 0.410, 0.326, 0.794, 0.007, 0.071, 0.150],   # V
])
#: Signs of Table 4: unknown everywhere (the extraction dropped every minus sign).
TABLE4_SIGN: np.ndarray = np.full(TABLE4_ABS.shape, np.nan)
#: Printed Overall row.
TABLE4_OVERALL_PRINTED: dict[str, float] = dict(zip(INPUTS, (0.267, 0.173, 0.95, 0.775, 3.981, 0.467, 0.345, 0.775)))
#: Printed importance rankings (1 = most important).
TABLE4_RANKING_PRINTED: dict[str, list[str]] = {
    "acc_zs": ["cs", "c", "b", "ms", "kt", "ks", "mu", "a"],
    "acc_theta": ["cs", "b", "kt", "mu", "ks", "ms", "c", "a"],
    "theta": ["cs", "b", "kt", "ms", "c", "mu", "a", "ks"],
    "d": ["cs", "b", "c", "ks", "a", "ms", "mu", "kt"],
    "V": ["cs", "b", "c", "kt", "mu", "ms", "a", "ks"],
    "Overall": ["cs", "b", "c", "kt", "ms", "mu", "ks", "a"],
}

_T5_NAMES = ("ks", "a", "b", "c", "cs", "ms", "mu", "kt")
_T5_LOWER = [
    [0.010809],
    [0.02408, 0.03267],
    [0.05971, 0.021901, 0.033559],
    [0.02115, 0.036093, 0.00138, 0.00317],
    [0.002793, 0.018035, 0.009852, 0.0029, 0.01974],
    [0.013265, 0.03433, 0.03299, 0.03088, 0.025822, 0.006979],
    [0.01582, 0.06024, 0.02253, 0.02764, 0.01116, 0.038952, 0.04084],
]
#: Table 5 |r| between inputs (order ks, a, b, c, cs, ms, mu, kt); signs unknown.
TABLE5_ABS: np.ndarray = np.eye(8)
for _i, _row in enumerate(_T5_LOWER, start=1):
    for _j, _v in enumerate(_row):
        TABLE5_ABS[_i, _j] = TABLE5_ABS[_j, _i] = _v

#: paper output -> our metric column (metrics.metrics_row names)
DEFAULT_OUTPUT_MAP: dict[str, str] = {
    "acc_zs": "rms_acc_zs_m_s2",
    "acc_theta": "rms_theta_ddot_rad_s2",
    "theta": "rms_theta_rad",
    "d": "rms_d_m",
    "V": "rms_v_m_s",
}


@dataclass
class OverallCheck:
    """Printed vs recomputed Overall (sum |PCC|) of Table 4."""

    names: list[str]
    printed: np.ndarray
    recomputed: np.ndarray
    tol: float

    @property
    def typos(self) -> list[str]:
        """Inputs whose printed Overall differs from the column sum by more than ``tol``."""
        return [n for n, p, r in zip(self.names, self.printed, self.recomputed) if abs(p - r) > self.tol]

    def ranking_recomputed(self) -> list[str]:
        """Overall ranking by the recomputed sums."""
        return [self.names[j] for j in np.argsort(-self.recomputed, kind="stable")]

    def ranking_printed_sums(self) -> list[str]:
        """Overall ranking implied by the printed sums (ties kept in column order)."""
        return [self.names[j] for j in np.argsort(-self.printed, kind="stable")]

    def to_table(self) -> Table:
        """One row per input: printed, recomputed, difference, typo flag."""
        rows = [[n, float(p), float(r), float(p - r), "TYPO" if abs(p - r) > self.tol else "ok"]
                for n, p, r in zip(self.names, self.printed, self.recomputed)]
        return Table(["input", "Overall printed", "sum |PCC| recomputed", "printed - recomputed", "check"], rows,
                     "Paper Table 4: Overall row recomputed from its own columns")


def overall_check(tol: float = 0.0015) -> OverallCheck:
    """Recompute Table 4's Overall row (sum over outputs of |PCC|) and flag entries off by more than ``tol``
    (default: the printed 3-decimal rounding of five summands, 5 x 0.0005, would allow 0.0025; 0.0015 suffices
    for the six consistent columns, which match to < 0.0005)."""
    rec = TABLE4_ABS.sum(axis=0)
    return OverallCheck(list(INPUTS), np.array([TABLE4_OVERALL_PRINTED[n] for n in INPUTS]), rec, tol)


def paper_ranking() -> dict[str, list[str]]:
    """The printed rankings (per output and "Overall")."""
    return {k: list(v) for k, v in TABLE4_RANKING_PRINTED.items()}


def table3() -> Table:
    """Table 3 as a table (input, unit, min, max)."""
    return Table(["input", "unit", "min", "max"], [[n, TABLE3_UNITS[n], lo, hi] for n, (lo, hi) in TABLE3.items()],
                 "Paper Table 3: uniform input ranges")


def table4() -> Table:
    """Table 4 as legible: |PCC| (signs lost), printed Overall, recomputed Overall, rankings."""
    chk = overall_check()
    rows: list[list[object]] = [[o] + [float(v) for v in TABLE4_ABS[i]] for i, o in enumerate(OUTPUTS)]
    rows.append(["Overall printed"] + [float(v) for v in chk.printed])
    rows.append(["Overall recomputed"] + [float(v) for v in chk.recomputed])
    rows.append(["Importance"] + [str(i + 1) for i in range(len(INPUTS))])
    rows.extend([[k, *v] for k, v in TABLE4_RANKING_PRINTED.items()])
    return Table(["|PCC| (sign lost)", *list(INPUTS)], rows, "Paper Table 4 (magnitudes; minus signs lost in source)")


def table5() -> Table:
    """Table 5 lower triangle (|r|, signs lost)."""
    rows = [[_T5_NAMES[i]] + [f"{TABLE5_ABS[i, j]:.6g}" if j < i else "" for j in range(7)] for i in range(1, 8)]
    return Table(["", *list(_T5_NAMES[:-1])], rows, "Paper Table 5: |input correlation| (signs lost)")


def table5_implied_n() -> float:
    """Sample size for which the 28 off-diagonal Table 5 values are typical null correlations: E[r^2] = 1/(n - 1)
    for independent inputs, so n = 1 + 1 / mean(r^2)."""
    off = TABLE5_ABS[np.tril_indices(8, -1)]
    return float(1.0 + 1.0 / np.mean(off**2))


# ----------------------------------------------------------------------------------------------------------------------
# comparison
# ----------------------------------------------------------------------------------------------------------------------
def _norm(s: str) -> str:
    return s.lower().replace("_", "")


def resolve_names(ours: Sequence[str], theirs: Sequence[str], mapping: Mapping[str, str] | None) -> dict[str, str]:
    """paper name -> our name; explicit mapping first, then case/underscore-insensitive match."""
    out: dict[str, str] = {}
    lut = {_norm(n): n for n in ours}
    for p in theirs:
        if mapping and p in mapping and mapping[p] in ours:
            out[p] = mapping[p]
        elif _norm(p) in lut:
            out[p] = lut[_norm(p)]
    return out


def paper_input_order(params: Sequence[str]) -> list[str]:
    """Our input names, those the paper has (:data:`INPUTS`, matched by :func:`resolve_names`) first in its order,
    then the others as given."""
    lut = resolve_names(params, INPUTS, None)
    return [lut[p] for p in INPUTS if p in lut] + [p for p in params if p not in lut.values()]


def paper_output_columns(columns: Iterable[str]) -> list[str]:
    """The metric columns of the paper's outputs (:data:`DEFAULT_OUTPUT_MAP`) present in ``columns``, in the
    paper's order."""
    have = set(columns)
    return [DEFAULT_OUTPUT_MAP[o] for o in OUTPUTS if DEFAULT_OUTPUT_MAP[o] in have]


def folded_ci(lo: float, hi: float) -> tuple[float, float]:
    """The interval of |r| for r in [lo, hi]: (0, max |end|) when it holds 0, else (min |end|, max |end|)."""
    return (0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi))), max(abs(lo), abs(hi))


def paper_pairs(names_out: Sequence[str], names_in: Sequence[str], output_map: Mapping[str, str] | None = None,
                input_map: Mapping[str, str] | None = None) -> Iterator[tuple[str, str, float, int | None, int | None]]:
    """Every paper Table 4 (output, input) pair in the paper's order, as ``(paper output, paper input, paper |PCC|,
    a, b)``: ``a`` / ``b`` index our ``names_out`` / ``names_in`` (None when the pair has no match of ours).

    ``output_map``: paper output -> our output name (default :data:`DEFAULT_OUTPUT_MAP`, then name match);
    ``input_map``: paper input -> our input name (default: case-insensitive name match, e.g. a -> A)."""
    omap = resolve_names(names_out, OUTPUTS, output_map or DEFAULT_OUTPUT_MAP)
    imap = resolve_names(names_in, INPUTS, input_map)
    for i, po in enumerate(OUTPUTS):
        for j, pi in enumerate(INPUTS):
            paper = float(TABLE4_ABS[i, j])
            if po in omap and pi in imap:
                yield po, pi, paper, list(names_out).index(omap[po]), list(names_in).index(imap[pi])
            else:
                yield po, pi, paper, None, None


def compare_pcc(ours: CorrTable, output_map: Mapping[str, str] | None = None,
                input_map: Mapping[str, str] | None = None) -> Table:
    """Side by side: for each paper (output, input) pair, the paper's |PCC|, our signed PCC with CI, |ours| - paper,
    and whether the paper's magnitude lies inside our CI of |PCC| (|lo|..|hi| folded).

    ``output_map`` / ``input_map``: as in :func:`paper_pairs`.
    """
    rows = []
    for po, pi, paper, a, b in paper_pairs(ours.names_out, ours.names_in, output_map, input_map):
        if a is None or b is None:
            rows.append([po, pi, paper, None, None, None, None, "n/a"])
            continue
        r, lo, hi = float(ours.r[a, b]), float(ours.lo[a, b]), float(ours.hi[a, b])
        alo, ahi = folded_ci(lo, hi)
        rows.append([po, pi, paper, r, lo, hi, abs(r) - paper, "yes" if alo <= paper <= ahi else "no"])
    return Table(["output", "input", "paper |PCC|", "ours PCC", "ours ci_lo", "ours ci_hi", "|ours| - paper",
                  "paper in our CI"], rows, "Our PCC vs paper Table 4 (paper signs unknown: compared on |PCC|)")


@dataclass
class RankingAgreement:
    """Per output (and "Overall"): Kendall tau-b between |coefficient| vectors, top-k overlap, same top-1."""

    names: list[str]
    tau: np.ndarray
    tau_p: np.ndarray
    topk: np.ndarray
    top1: list[bool]
    k: int
    ours_rank: dict[str, list[str]]
    paper_rank: dict[str, list[str]]

    def to_table(self) -> Table:
        """One row per output."""
        rows = [[n, float(t), float(p), float(o), "yes" if t1 else "no", " > ".join(self.ours_rank[n]),
                 " > ".join(self.paper_rank[n])]
                for n, t, p, o, t1 in zip(self.names, self.tau, self.tau_p, self.topk, self.top1)]
        return Table(["output", "Kendall tau", "tau p-value", f"top-{self.k} overlap", "same top-1", "ours",
                      "paper"], rows, "Ranking agreement with paper Table 4")


def ranking_agreement(ours: CorrTable, output_map: Mapping[str, str] | None = None,
                      input_map: Mapping[str, str] | None = None, k: int = 3) -> RankingAgreement:
    """Compare our importance (|PCC|, and Overall = sum |PCC|) with the paper's, over the inputs both have.

    Kendall tau-b is computed between the |PCC| vectors (ties handled), so it measures ordering agreement of all
    inputs; top-k overlap is |ours top k intersect paper top k| / k. The paper's Overall uses the recomputed sums.
    """
    omap = resolve_names(ours.names_out, OUTPUTS, output_map or DEFAULT_OUTPUT_MAP)
    imap = resolve_names(ours.names_in, INPUTS, input_map)
    pins = [p for p in INPUTS if p in imap]
    jp = [INPUTS.index(p) for p in pins]
    jo = [ours.names_in.index(imap[p]) for p in pins]
    names, taus, ps, tks, t1s = [], [], [], [], []
    orank: dict[str, list[str]] = {}
    prank: dict[str, list[str]] = {}
    ours_sum = np.zeros(len(pins))
    paper_sum = np.zeros(len(pins))
    for i, po in enumerate(OUTPUTS):
        if po not in omap:
            continue
        a = np.abs(ours.r[ours.names_out.index(omap[po]), jo])
        b = TABLE4_ABS[i, jp]
        ours_sum += a
        paper_sum += b
        names.append(po)
        _add(a, b, pins, k, taus, ps, tks, t1s, orank, prank, po)
    if names:
        names.append("Overall")
        _add(ours_sum, paper_sum, pins, k, taus, ps, tks, t1s, orank, prank, "Overall")
    return RankingAgreement(names, np.array(taus), np.array(ps), np.array(tks), t1s, k, orank, prank)


def _add(a, b, pins, k, taus, ps, tks, t1s, orank, prank, name) -> None:
    res = _st.kendalltau(a, b)
    oa, ob = np.argsort(-a, kind="stable"), np.argsort(-b, kind="stable")
    kk = min(k, len(pins))
    taus.append(float(res.statistic))
    ps.append(float(res.pvalue))
    tks.append(len(set(oa[:kk]) & set(ob[:kk])) / kk)
    t1s.append(bool(oa[0] == ob[0]))
    orank[name] = [pins[j] for j in oa]
    prank[name] = [pins[j] for j in ob]


def compare_roads(ours, output_map: Mapping[str, str] | None = None,
                  input_map: Mapping[str, str] | None = None) -> Table:
    """Per paper (output, input) pair, the paper's |PCC| against our PCC over R road realisations
    (``analysis.stats.RoadPCC``): mean, SD and min-max of |PCC| across roads, the total standard error of the
    road mean, ``se = sqrt((fisher_half / 1.96)^2 + SD^2 / R)`` (design sampling, common to every road, plus road
    realisation), and verdicts: is the paper's value inside our road range of |PCC|; is it within 2 se of our
    |mean|; is our mean distinguishable from 0 (|mean| > 2 se). ``output_map`` / ``input_map``: as in
    :func:`paper_pairs`."""
    rows = []
    for po, pi, paper, a, b in paper_pairs(ours.names_out, ours.names_in, output_map, input_map):
        if a is None or b is None:
            rows.append([po, pi, paper, *[None] * 8])
            continue
        r = ours.r[:, a, b]
        mean, sd = float(r.mean()), float(ours.sd[a, b])
        se = float(np.sqrt((ours.fisher_half[a, b] / 1.96) ** 2 + sd**2 / ours.roads))
        ar = np.abs(r)
        inside = bool(ar.min() <= paper <= ar.max())
        near = abs(abs(mean) - paper) <= 2 * se
        rows.append([po, pi, paper, mean, sd, float(ar.min()), float(ar.max()), se,
                     "yes" if inside else "no", "yes" if near else "no", "yes" if abs(mean) > 2 * se else "no"])
    return Table(["output", "input", "paper |PCC|", "ours mean PCC", "SD across roads", "min |PCC| over roads",
                  "max |PCC| over roads", "se of the mean", "paper in road range", "paper within 2 se",
                  "ours != 0 (> 2 se)"], rows,
                 f"Our PCC over R = {ours.roads} roads vs paper Table 4 (paper signs unknown: compared on |PCC|)")
