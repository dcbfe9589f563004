"""Variance-based (Sobol') sensitivity indices through SALib, on SALib's own sampling design.

SALib-style verbs:

* :func:`make_problem` -- SALib problem dict from names and bounds (uniform inputs).
* :func:`sample` -- Saltelli's extension of a scrambled Sobol' sequence (``SALib.sample.sobol.sample``); N is the
  number of base points (use a power of 2); the design has ``N (k + 2)`` rows (``N (2k + 2)`` with second order).
* :func:`analyze` -- first-order S1 and total ST (Saltelli 2010 / Jansen estimators, ``SALib.analyze.sobol``) with
  bootstrap CIs, for one or several outputs.
* :func:`convergence` -- indices and CI half-widths for increasing N (prefixes of one design, so the points are
  nested), from a model function or a precomputed output matrix.
* :func:`pcc_convergence` -- the same idea for Pearson coefficients of a Monte Carlo sample (CI width vs N).

Sobol indices need their own design: the PCC sample (plain Monte Carlo / LHS) cannot be reused for them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

# SALib is imported where it samples or analyses, not here: it brings pandas (~0.3 s of CPU), and every one-test
# summary imports this module's result types through analysis.figures
from .stats import Table, pcc

__all__ = [
    "PCCConvergence",
    "SobolConvergence",
    "SobolResult",
    "analyze",
    "convergence",
    "design_size",
    "ishigami",
    "ishigami_analytic",
    "make_problem",
    "pcc_convergence",
    "sample",
]


def make_problem(names: Sequence[str], bounds: Sequence[Sequence[float]]) -> dict:
    """SALib problem dict ``{"num_vars", "names", "bounds"}`` for independent uniform inputs."""
    names = list(names)
    bounds = [[float(a), float(b)] for a, b in bounds]
    if len(names) != len(bounds):
        raise ValueError("names and bounds differ in length")
    for nm, (a, b) in zip(names, bounds):
        if not b > a:
            raise ValueError(f"bounds of {nm!r} must satisfy lo < hi, got {a}, {b}")
    return {"num_vars": len(names), "names": names, "bounds": bounds}


def design_size(problem: dict, N: int, calc_second_order: bool = False) -> int:
    """Number of model runs of the Saltelli design for N base points."""
    k = problem["num_vars"]
    return N * (2 * k + 2 if calc_second_order else k + 2)


def _salib_seed(seed: int | None) -> int | None:
    # SALib's analyze() treats a falsy seed (0) as "unseeded"; map every int seed to a fixed non-zero one.
    if seed is None:
        return None
    return int(np.random.default_rng(seed).integers(1, 2**31 - 1))


def sample(problem: dict, N: int, seed: int | None = 0, calc_second_order: bool = False) -> np.ndarray:
    """Saltelli/Sobol' design, shape (design_size, k), scaled to the problem bounds (scrambled, seeded)."""
    if N < 2 or (N & (N - 1)) != 0:
        raise ValueError(f"N must be a power of 2 >= 2 for a balanced Sobol' sequence, got {N}")
    from SALib.sample import sobol as _sa_sample  # on first use: see the module's imports

    return _sa_sample.sample(problem, N, calc_second_order=calc_second_order, scramble=True, seed=seed)


@dataclass
class SobolResult:
    """S1, ST and CI half-widths (SALib: z_q x bootstrap standard deviation), shape (n_outputs, n_inputs)."""

    names_in: list[str]
    names_out: list[str]
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    N: int
    conf: float
    num_resamples: int
    seed: int | None
    S2: np.ndarray | None = None
    S2_conf: np.ndarray | None = None

    def to_table(self) -> Table:
        """Long table: output, input, S1, S1 CI half-width, ST, ST CI half-width."""
        lvl = round(self.conf * 100)
        rows = [[o, i, float(self.S1[a, b]), float(self.S1_conf[a, b]), float(self.ST[a, b]),
                 float(self.ST_conf[a, b])]
                for a, o in enumerate(self.names_out) for b, i in enumerate(self.names_in)]
        return Table(["output", "input", "S1", f"S1_ci{lvl}_half", "ST", f"ST_ci{lvl}_half"], rows,
                     f"Sobol indices (N = {self.N} base points, bootstrap B = {self.num_resamples}, "
                     f"seed = {self.seed})")

    def s2_table(self) -> Table:
        """Long table of the second-order indices: output, input i, input j (i < j), S2, its CI half-width."""
        if self.S2 is None or self.S2_conf is None:
            raise ValueError("no second-order indices: analyze(..., calc_second_order=True) on a design with them")
        lvl = round(self.conf * 100)
        k = len(self.names_in)
        rows = [[o, self.names_in[i], self.names_in[j], float(self.S2[a, i, j]), float(self.S2_conf[a, i, j])]
                for a, o in enumerate(self.names_out) for i in range(k) for j in range(i + 1, k)]
        return Table(["output", "input i", "input j", "S2", f"S2_ci{lvl}_half"], rows,
                     f"Second-order Sobol indices (N = {self.N} base points, bootstrap B = {self.num_resamples})")

    def ranking(self, which: str = "ST") -> dict[str, list[str]]:
        """Per output, inputs by decreasing ST (or S1)."""
        v = self.ST if which == "ST" else self.S1
        return {o: [self.names_in[j] for j in np.argsort(-v[i], kind="stable")] for i, o in enumerate(self.names_out)}


def analyze(problem: dict, Y: np.ndarray, seed: int | None = 0, names_out: Sequence[str] | None = None,
            calc_second_order: bool = False, num_resamples: int = 1000, conf_level: float = 0.95) -> SobolResult:
    """First-order and total Sobol indices for each column of Y (rows in :func:`sample` order)."""
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    k = problem["num_vars"]
    step = 2 * k + 2 if calc_second_order else k + 2
    if Y.shape[0] % step:
        raise ValueError(f"Y has {Y.shape[0]} rows, not a multiple of {step} (design of {k} inputs, "
                         f"calc_second_order={calc_second_order})")
    N = Y.shape[0] // step
    names_out = list(names_out) if names_out is not None else [f"y{i}" for i in range(Y.shape[1])]
    m = Y.shape[1]
    S1, S1c, ST, STc = (np.full((m, k), np.nan) for _ in range(4))
    S2 = np.full((m, k, k), np.nan) if calc_second_order else None
    S2c = np.full((m, k, k), np.nan) if calc_second_order else None
    from SALib.analyze import sobol as _sa_sobol  # on first use: see the module's imports

    for i in range(m):
        y = Y[:, i]
        if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
            warnings.warn(f"output {names_out[i]!r} is constant or non-finite; its Sobol indices are NaN",
                          stacklevel=2)
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            si = _sa_sobol.analyze(problem, y, calc_second_order=calc_second_order, num_resamples=num_resamples,
                                   conf_level=conf_level, print_to_console=False, seed=_salib_seed(seed))
        S1[i], S1c[i], ST[i], STc[i] = si["S1"], si["S1_conf"], si["ST"], si["ST_conf"]
        if calc_second_order:
            S2[i], S2c[i] = si["S2"], si["S2_conf"]
    return SobolResult(list(problem["names"]), names_out, S1, S1c, ST, STc, N, conf_level, num_resamples, seed,
                       S2, S2c)


@dataclass
class SobolConvergence:
    """Indices versus N: arrays of shape (len(Ns), n_outputs, n_inputs)."""

    Ns: np.ndarray
    runs: np.ndarray
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    names_in: list[str]
    names_out: list[str]

    def converged_N(self, tol: float = 0.05) -> dict[str, int | None]:
        """Per output, the smallest N from which every S1/ST CI half-width stays <= tol (None if never)."""
        out: dict[str, int | None] = {}
        for i, o in enumerate(self.names_out):
            w = np.maximum(np.nanmax(self.S1_conf[:, i], axis=1), np.nanmax(self.ST_conf[:, i], axis=1))
            ok = w <= tol
            idx = None
            for j in range(len(ok)):
                if np.all(ok[j:]):
                    idx = j
                    break
            out[o] = int(self.Ns[idx]) if idx is not None else None
        return out

    def to_table(self) -> Table:
        """Long table N, runs, output, input, S1, S1 CI, ST, ST CI."""
        rows = [[int(N), int(R), o, nm, float(self.S1[a, i, j]), float(self.S1_conf[a, i, j]),
                 float(self.ST[a, i, j]), float(self.ST_conf[a, i, j])]
                for a, (N, R) in enumerate(zip(self.Ns, self.runs))
                for i, o in enumerate(self.names_out) for j, nm in enumerate(self.names_in)]
        return Table(["N", "runs", "output", "input", "S1", "S1_ci_half", "ST", "ST_ci_half"], rows,
                     "Sobol convergence with N")


def convergence(problem: dict, func_or_Y: Callable[[np.ndarray], np.ndarray] | np.ndarray, Ns: Sequence[int],
                seed: int | None = 0, names_out: Sequence[str] | None = None, num_resamples: int = 500,
                conf_level: float = 0.95) -> SobolConvergence:
    """Sobol indices for each N in ``Ns`` (powers of 2, ascending), all from one nested design.

    ``func_or_Y`` is either ``f(X) -> Y`` (n,) or (n, m), evaluated once on the design for max(Ns), or the output
    matrix already computed on ``sample(problem, max(Ns), seed)``; each N uses the first ``N (k + 2)`` rows (a
    prefix of a scrambled Sobol' sequence is itself balanced when N is a power of 2).
    """
    Ns = np.array(sorted(int(n) for n in Ns))
    k = problem["num_vars"]
    if callable(func_or_Y):
        X = sample(problem, int(Ns[-1]), seed)
        Y = np.asarray(func_or_Y(X), dtype=float)
    else:
        Y = np.asarray(func_or_Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    step = k + 2
    if Y.shape[0] < Ns[-1] * step:
        raise ValueError(f"Y has {Y.shape[0]} rows, fewer than {Ns[-1]} x {step}")
    res = [analyze(problem, Y[: N * step], seed, names_out, False, num_resamples, conf_level) for N in Ns]
    def st(a):
        return np.stack([getattr(r, a) for r in res])
    return SobolConvergence(Ns, Ns * step, st("S1"), st("S1_conf"), st("ST"), st("ST_conf"),
                            res[0].names_in, res[0].names_out)


@dataclass
class PCCConvergence:
    """Pearson coefficients and CI widths for growing prefixes of a Monte Carlo sample: (len(Ns), m, k)."""

    Ns: np.ndarray
    r: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    names_in: list[str]
    names_out: list[str]

    @property
    def width(self) -> np.ndarray:
        """CI width hi - lo."""
        return self.hi - self.lo

    def required_N(self, half_width: float = 0.05, r: float = 0.0, conf: float = 0.95) -> int:
        """Runs needed for a Fisher-z CI half-width <= ``half_width`` at correlation ``r`` (worst case r = 0)."""
        from scipy.stats import norm

        q = norm.ppf(0.5 + conf / 2.0)
        # half-width of tanh(z +- q/sqrt(n-3)) around r ~ (1 - r^2) q / sqrt(n - 3)
        return int(np.ceil((q * (1 - r**2) / half_width) ** 2 + 3))

    def to_table(self) -> Table:
        """Long table N, output, input, r, lo, hi, width."""
        rows = [[int(N), o, nm, float(self.r[a, i, j]), float(self.lo[a, i, j]), float(self.hi[a, i, j]),
                 float(self.hi[a, i, j] - self.lo[a, i, j])]
                for a, N in enumerate(self.Ns) for i, o in enumerate(self.names_out)
                for j, nm in enumerate(self.names_in)]
        return Table(["N", "output", "input", "pcc", "ci_lo", "ci_hi", "ci_width"], rows, "PCC convergence with N")


def pcc_convergence(X: np.ndarray, Y: np.ndarray, Ns: Sequence[int] | None = None,
                    names_in: Sequence[str] | None = None, names_out: Sequence[str] | None = None,
                    conf: float = 0.95) -> PCCConvergence:
    """PCC and its Fisher-z CI on the first N runs, for each N (default: ~10 log-spaced values from 10 to n).

    The runs must be in random (sampling) order, so that every prefix is itself a random sample.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    n = X.shape[0]
    if Ns is None:
        Ns = np.unique(np.geomspace(min(10, n), n, num=10).astype(int))
    Ns = np.array(sorted(int(v) for v in Ns if 5 <= v <= n))
    tabs = [pcc(X[:N], Y[:N], names_in, names_out, conf) for N in Ns]
    return PCCConvergence(Ns, np.stack([t.r for t in tabs]), np.stack([t.lo for t in tabs]),
                          np.stack([t.hi for t in tabs]), tabs[0].names_in, tabs[0].names_out)


# ----------------------------------------------------------------------------------------------------------------------
# reference test function
# ----------------------------------------------------------------------------------------------------------------------
def ishigami(X: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami-Homma function sin x1 + a sin^2 x2 + b x3^4 sin x1, inputs uniform on [-pi, pi]^3."""
    X = np.asarray(X, dtype=float)
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def ishigami_analytic(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Exact (S1, ST) of the Ishigami function."""
    pi = np.pi
    v1 = 0.5 * (1 + b * pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v
