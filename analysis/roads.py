"""Road-realisation tables of a campaign directory: the same design on R roads -> PCC per road, mean, spread
(min-max, SD) beside the one-road Fisher CI, the Overall ranking's stability across roads and bootstrap, and the
difference to a variant campaign (e.g. servo posts instead of ideal ones) on the same design and roads."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper as P
from . import stats as S
from .campaign import CampaignError, load_dir_campaign, read_metrics_csv

__all__ = ["road_outputs", "road_tables", "variant_table"]


def road_outputs(d: str | Path) -> tuple[np.ndarray, list[np.ndarray], list[str], list[str], np.ndarray]:
    """metrics.csv of a campaign directory -> X (n, k) of the design points finished on every road, the outputs
    on each road (R arrays (n, m), rows aligned with X), input names (paper order), output names, design index."""
    d = Path(d)
    c = load_dir_campaign(d)
    _header, cols, _ids = read_metrics_csv(d / "metrics.csv")
    params = list(c.names) if c else []
    names_in = P.paper_input_order(params)
    names_out = P.paper_output_columns(cols)
    road = cols.get("road", np.zeros(cols["index"].size))
    roads = sorted({int(r) for r in road[np.isfinite(road)]})
    by_road = []
    for r in roads:
        m = road == r
        idx = cols["index"][m]
        X = np.column_stack([cols[p][m] for p in names_in])
        Y = np.column_stack([cols[o][m] for o in names_out])
        ok = np.isfinite(X).all(axis=1) & np.isfinite(Y).all(axis=1)
        by_road.append({int(i): (x, y) for i, x, y, k in zip(idx, X, Y, ok) if k})
    common = sorted(set.intersection(*[set(b) for b in by_road])) if by_road else []
    if len(common) < 4:
        raise CampaignError(f"{d}: {len(common)} design points finished on every road; the statistics need at "
                            "least 4 runs")
    X = np.array([by_road[0][i][0] for i in common])
    Ys = [np.array([b[i][1] for i in common]) for b in by_road]
    return X, Ys, names_in, names_out, np.array(common)


def road_tables(d: str | Path, B: int = 1000, seed: int = 0) -> S.RoadPCC:
    """The road-realisation PCC of a campaign directory (see :func:`analysis.stats.road_pcc`)."""
    X, Ys, names_in, names_out, _idx = road_outputs(d)
    return S.road_pcc(X, Ys, names_in, names_out, B=B, seed=seed)


def variant_table(base: S.RoadPCC, variant: S.RoadPCC, base_name: str, variant_name: str) -> S.Table:
    """Per cell: mean PCC of both campaigns, the difference, and its uncertainty across roads (paired by road
    when both ran the same number of roads: SD of the per-road differences / sqrt(R))."""
    if base.names_in != variant.names_in or base.names_out != variant.names_out:
        raise CampaignError("variant campaign has other inputs or outputs; no comparison")
    paired = base.roads == variant.roads
    rows = []
    for a, o in enumerate(base.names_out):
        for b, i in enumerate(base.names_in):
            diff = variant.r[:, a, b] - base.r[:, a, b] if paired else None
            dm = float(variant.mean[a, b] - base.mean[a, b])
            if paired and base.roads > 1:
                se = float(diff.std(ddof=1) / np.sqrt(base.roads))
            else:
                se = float(np.sqrt(base.sd[a, b] ** 2 / base.roads + variant.sd[a, b] ** 2 / variant.roads))
            rows.append([o, i, float(base.mean[a, b]), float(variant.mean[a, b]), dm, se,
                         float(abs(dm) / se) if se > 0 else float("inf")])
    how = "paired by road" if paired else "unpaired"
    return S.Table(["output", "input", f"mean PCC {base_name}", f"mean PCC {variant_name}", "difference",
                    f"SE of the difference ({how})", "|difference| / SE"], rows,
                   f"{variant_name} - {base_name}: mean PCC over roads")
