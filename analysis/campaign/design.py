"""The design: unit-hypercube samples (``scipy.stats.qmc``, seeded) mapped through the parameter distributions;
the same design runs on every road realisation (common random numbers within a road)."""

from __future__ import annotations

import csv
import os
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .spec import SAMPLERS, CampaignError, run_id

if TYPE_CHECKING:
    from .spec import Campaign

__all__ = ["design_matrix", "unit_design", "write_csv", "write_design"]


def unit_design(sampler: str, n: int, k: int, seed: int) -> np.ndarray:
    """(n, k) points in [0, 1)^k: ``lhs`` (Latin hypercube), ``sobol`` (scrambled Sobol'; n a power of 2 keeps it
    balanced) or ``random`` (independent uniforms), all seeded with ``numpy.random.default_rng(seed)``."""
    from scipy.stats import qmc  # imported when needed (campaign workers do not sample)

    rng = np.random.default_rng(seed)
    if sampler == "lhs":
        return qmc.LatinHypercube(d=k, rng=rng).random(n)
    if sampler == "sobol":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "balance properties ... n not a power of 2"
            return qmc.Sobol(d=k, scramble=True, rng=rng).random(n)
    if sampler == "random":
        return rng.random((n, k))
    raise CampaignError(f"sampler {sampler!r}: allowed {list(SAMPLERS)}")


def design_matrix(c: Campaign) -> np.ndarray:
    """(n_runs, k) parameter values of campaign ``c``, columns in ``c.names`` order (saltelli via SALib)."""
    k = len(c.parameters)
    if c.sampler == "saltelli":
        from ..sobol import sample

        return sample(c.sobol_problem(), c.n, seed=c.seed)
    U = unit_design(c.sampler, c.n, k, c.seed)
    return np.column_stack([d.ppf(U[:, j]) for j, d in enumerate(c.parameters.values())]) if k else U


def _fmt(v: Any) -> Any:
    return repr(float(v)) if isinstance(v, (float, np.floating)) else v


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """Write a CSV atomically (temporary file + rename); floats as shortest round-trip repr (exact)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([_fmt(v) for v in r])
    os.replace(tmp, path)


def write_design(c: Campaign, out: Path, X: np.ndarray) -> None:
    """DIR/design.csv: one row per (road, sample): run_id, index, road, road_seed, the parameters (exact)."""
    seeds = c.road_seeds()
    write_csv(out / "design.csv", ["run_id", "index", "road", "road_seed", *c.names],
              ([run_id(i, r), i, r, seeds[r], *map(float, X[i])] for r in range(c.roads) for i in range(X.shape[0])))
