"""PCC of one design on R independent road realisations: the spread across roads and the bootstrap stability of
the Overall ranking."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from .arrays import _as_2d, _names
from .table import Table


def _pcc_batch(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pearson r of (..., n, m) outputs with (..., n, k) inputs -> (..., m, k)."""
    Xc = X - X.mean(axis=-2, keepdims=True)
    Yc = Y - Y.mean(axis=-2, keepdims=True)
    cov = np.einsum("...ni,...nj->...ij", Yc, Xc)
    return cov / np.sqrt(np.einsum("...ni,...ni->...i", Yc, Yc)[..., :, None]
                         * np.einsum("...nj,...nj->...j", Xc, Xc)[..., None, :])


def _ranks_desc(v: np.ndarray) -> np.ndarray:
    """1-based rank of each entry along the last axis, largest first (ties: first wins)."""
    return np.argsort(np.argsort(-v, axis=-1, kind="stable"), axis=-1, kind="stable") + 1


@dataclass
class RoadPCC:
    """PCC of the same design on R road realisations.

    ``r`` (R, m, k) per road; ``fisher_half`` (m, k): half-width of the 95 % Fisher-z CI of one road's PCC at the
    mean r (the design-sampling uncertainty the single-road tables show); ``overall`` (R, k) sum over outputs of
    |PCC| per road; ``boot_rank_p`` (k,): bootstrap over design points (the same resample on every road) of the
    probability that an input keeps the rank of the road-mean Overall; ``B`` resamples, ``seed``.
    """

    names_in: list[str]
    names_out: list[str]
    r: np.ndarray
    n: int
    fisher_half: np.ndarray
    boot_rank_p: np.ndarray
    B: int
    seed: int
    conf: float = 0.95

    @property
    def roads(self) -> int:
        """R."""
        return int(self.r.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """(m, k) mean PCC over roads."""
        return self.r.mean(axis=0)

    @property
    def sd(self) -> np.ndarray:
        """(m, k) standard deviation across roads (ddof 1; 0 for one road)."""
        return self.r.std(axis=0, ddof=1) if self.roads > 1 else np.zeros(self.r.shape[1:])

    @property
    def overall(self) -> np.ndarray:
        """(R, k) Overall row (sum |PCC| over outputs) per road."""
        return np.abs(self.r).sum(axis=1)

    @property
    def overall_mean(self) -> np.ndarray:
        """(k,) Overall of the road-mean PCC."""
        return np.abs(self.mean).sum(axis=0)

    def to_table(self) -> Table:
        """One row per (output, input): mean over roads, SD, min, max, each road, the Fisher half-width."""
        lvl = round(self.conf * 100)
        rows = []
        for a, o in enumerate(self.names_out):
            for b, i in enumerate(self.names_in):
                x = self.r[:, a, b]
                rows.append([o, i, float(x.mean()), float(self.sd[a, b]), float(x.min()), float(x.max()),
                             float(x.max() - x.min()), float(self.fisher_half[a, b]),
                             *[float(v) for v in x]])
        return Table(["output", "input", "mean PCC", "SD across roads", "min", "max", "range",
                      f"Fisher {lvl} % half-width (one road)", *[f"road {r + 1}" for r in range(self.roads)]],
                     rows, f"PCC over R = {self.roads} road realisations (same design, n = {self.n} each)")

    def ranking_table(self) -> Table:
        """Overall ranking stability: rank of the road-mean Overall, its rank on each road, share of roads with
        the same rank, bootstrap P(same rank)."""
        om = self.overall_mean
        rank_mean = _ranks_desc(om)
        rank_roads = _ranks_desc(self.overall)  # (R, k)
        rows = []
        for j in np.argsort(-om, kind="stable"):
            rows.append([self.names_in[j], float(om[j]), int(rank_mean[j]),
                         " ".join(str(int(v)) for v in rank_roads[:, j]),
                         float(np.mean(rank_roads[:, j] == rank_mean[j])), float(self.boot_rank_p[j]),
                         float(self.overall[:, j].min()), float(self.overall[:, j].max())])
        return Table(["input", "Overall (mean PCC)", "rank", "rank per road", "share of roads same rank",
                      f"bootstrap P(same rank) (B = {self.B})", "Overall min over roads", "Overall max over roads"],
                     rows, f"Overall ranking across R = {self.roads} roads and bootstrap over design points")


def road_pcc(X: np.ndarray, Ys: Sequence[np.ndarray], names_in: Sequence[str] | None = None,
             names_out: Sequence[str] | None = None, B: int = 1000, seed: int = 0, conf: float = 0.95) -> RoadPCC:
    """PCC per road of one design ``X`` (n, k) and the outputs ``Ys`` on each road (R arrays (n, m), rows aligned
    with X), the spread across roads, and the bootstrap of the road-mean Overall ranking (design points
    resampled, the same resample on every road, ``B`` times with ``default_rng(seed)``)."""
    X = _as_2d(X, "X")
    Yr = np.stack([_as_2d(y, "Y") for y in Ys])  # (R, n, m)
    if Yr.shape[1] != X.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows, the road outputs {Yr.shape[1]}")
    n, k = X.shape
    r = _pcc_batch(X[None], Yr)  # (R, m, k)
    q = _st.norm.ppf(0.5 + conf / 2.0)
    z = np.arctanh(np.clip(r.mean(axis=0), -1 + 1e-16, 1 - 1e-16))
    fisher_half = (np.tanh(z + q / np.sqrt(n - 3)) - np.tanh(z - q / np.sqrt(n - 3))) / 2.0
    point_rank = _ranks_desc(np.abs(r.mean(axis=0)).sum(axis=0))
    rng = np.random.default_rng(seed)
    same = np.zeros(k)
    done = 0
    while done < B:
        b = min(50, B - done)
        idx = rng.integers(0, n, (b, n))
        rb = _pcc_batch(X[idx][:, None], Yr[:, idx].transpose(1, 0, 2, 3))  # (b, R, m, k)
        ov = np.abs(rb.mean(axis=1)).sum(axis=1)  # (b, k)
        same += (_ranks_desc(ov) == point_rank).sum(axis=0)
        done += b
    return RoadPCC(_names(names_in, k, "x"), _names(names_out, Yr.shape[2], "y"), r, n, fisher_half,
                   same / max(B, 1), B, seed, conf)
