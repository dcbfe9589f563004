"""The report of a campaign directory: metrics.csv -> the statistics, the road-realisation tables, the Sobol
results of a Saltelli directory, one run's time histories (Fig 7) -> tables (DIR/report/tables) and one HTML page
(:func:`analysis.report.build_report`). ``python -m analysis report`` (analysis.cli) calls :func:`campaign_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import paper as P
from .campaign import (
    TIME_HISTORY_CHANNELS,
    Campaign,
    CampaignError,
    load_dir_campaign,
    read_metrics_csv,
    read_run,
)
from .campaign.collect import LEAD_COLUMNS

__all__ = ["campaign_report", "overall_bootstrap", "sobol_results"]


def _xy(d: Path, c: Campaign | None, outputs: Sequence[str] | None = None, road: int | None = 0):
    """metrics.csv -> X (paper input order where names match), Y (paper output order), names, run ids, index;
    ``road``: only the runs of that road realisation (None: every row)."""
    header, cols, ids = read_metrics_csv(d / "metrics.csv")
    if road is not None and "road" in cols:
        m = cols["road"] == road
        cols = {k: v[m] for k, v in cols.items()}
        ids = [i for i, k in zip(ids, m) if k]
    first_metric = next((i for i, h in enumerate(header) if h.startswith(("rms_", "peak_", "awz_"))), len(header))
    params = [h for h in header[len(LEAD_COLUMNS):first_metric]]
    if c is not None:
        params = [p for p in c.names if p in cols]
    ordered = P.paper_input_order(params)
    outs = list(outputs) if outputs else P.paper_output_columns(cols)
    X = np.column_stack([cols[p] for p in ordered])
    Y = np.column_stack([cols[o] for o in outs])
    return X, Y, ordered, outs, ids, cols["index"]


def sobol_results(d: Path):
    """(SobolResult, SobolConvergence, notes) from a Sobol campaign directory (metrics.csv in design order)."""
    from .sobol import analyze, convergence

    c = load_dir_campaign(d)
    if c is None or c.sampler != "saltelli":
        raise CampaignError(f"{d}: not a saltelli campaign directory")
    _header, cols, _ids = read_metrics_csv(d / "metrics.csv")
    idx = cols["index"]
    if idx.size != c.n_runs or not np.array_equal(idx, np.arange(c.n_runs)):
        raise CampaignError(f"{d}: metrics.csv has {idx.size} rows, the Saltelli design {c.n_runs}")
    outs = P.paper_output_columns(cols)
    Y = np.column_stack([cols[o] for o in outs])
    notes = []
    if not np.all(np.isfinite(Y)):
        notes.append(f"Sobol: {int((~np.isfinite(Y)).any(axis=1).sum())} failed runs; indices of affected outputs "
                     "are NaN (a Saltelli design cannot drop runs).")
    prob = c.sobol_problem()
    second = Y.shape[0] == c.n * (2 * prob["num_vars"] + 2)  # a design with the second-order rows
    res = analyze(prob, Y, seed=c.seed, names_out=outs, calc_second_order=second)
    Ns = [2**i for i in range(3, int(np.log2(c.n)) + 1)] or [c.n]
    conv = convergence(prob, Y, Ns, seed=c.seed, names_out=outs, num_resamples=300)
    return res, conv, notes


def overall_bootstrap(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str], B: int = 1000, seed: int = 0,
                      conf: float = 0.95):
    """Uncertainty of the paper's Overall row (sum over outputs of |PCC| per input) and of its ranking: bootstrap
    over runs (B resamples, seeded). Returns a Table: input, Overall, percentile CI, P(rank = point-estimate rank),
    modal rank."""
    from . import stats as S

    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    n, k = X.shape

    def overall(idx: np.ndarray) -> np.ndarray:  # idx (b, n) -> (b, k)
        Xb, Yb = X[idx], Y[idx]
        Xc = Xb - Xb.mean(axis=1, keepdims=True)
        Yc = Yb - Yb.mean(axis=1, keepdims=True)
        cov = np.einsum("bni,bnj->bij", Yc, Xc)
        r = cov / np.sqrt(np.einsum("bni,bni->bi", Yc, Yc)[:, :, None] * np.einsum("bnj,bnj->bj", Xc, Xc)[:, None])
        return np.abs(r).sum(axis=1)

    point = overall(np.arange(n)[None])[0]
    rng = np.random.default_rng(seed)
    boots = np.concatenate([overall(rng.integers(0, n, (min(100, B - b0), n))) for b0 in range(0, B, 100)])
    rank_point = np.argsort(np.argsort(-point, kind="stable"), kind="stable")
    ranks = np.argsort(np.argsort(-boots, axis=1, kind="stable"), axis=1, kind="stable")
    lo, hi = np.quantile(boots, [(1 - conf) / 2, (1 + conf) / 2], axis=0)
    rows = []
    for j in np.argsort(-point, kind="stable"):
        modal = np.bincount(ranks[:, j], minlength=k)
        rows.append([names_in[j], float(point[j]), float(lo[j]), float(hi[j]), int(rank_point[j]) + 1,
                     float(np.mean(ranks[:, j] == rank_point[j])), int(np.argmax(modal)) + 1])
    lvl = round(conf * 100)
    return S.Table(["input", "Overall (sum |PCC|)", f"ci{lvl}_lo", f"ci{lvl}_hi", "rank", "P(same rank)",
                    "modal rank"], rows, f"Overall row: bootstrap over runs (B = {B}, seed = {seed})")


def _live_summary_link(rep: Path, live_summary: str | Path | None) -> str | None:
    """The live test's summary page to link: the one given (remembered in ``rep/live_summary.txt``), else the one
    remembered from an earlier report of this directory, so rerunning ``report`` keeps the link."""
    memo = rep / "live_summary.txt"
    if live_summary is not None:
        rep.mkdir(parents=True, exist_ok=True)
        memo.write_text(str(Path(live_summary).resolve()) + "\n", encoding="utf-8")
        return str(live_summary)
    if memo.exists():
        remembered = memo.read_text(encoding="utf-8").strip()
        if remembered and Path(remembered).exists():
            return remembered
    return None


def campaign_report(d: str | Path, sobol_dir: str | Path | None = None, n_boot: int = 1000,
                    out: str | Path | None = None, log=print, variant_dir: str | Path | None = None,
                    live_summary: str | Path | None = None, verbose: bool = False) -> Path:
    """Tables (DIR/report/tables/*.csv|md) and one HTML report (DIR/report/report.html) of a campaign directory
    with metrics.csv; Sobol results from ``sobol_dir`` (or DIR/sobol if present); the road-realisation tables;
    with ``variant_dir`` (the same design on the same roads, e.g. servo posts) the difference per cell. Returns the
    HTML path. ``live_summary``: a test summary page (analysis.summary) linked from the report's summary box (kept
    from an earlier report of the directory when not given); ``verbose``: the ranking tables also on the terminal
    as plain aligned text (else one line saying where they are)."""
    from . import stats as S
    from .report import analyse, build_report, write_tables

    d = Path(d)
    c = load_dir_campaign(d)
    X, Y, names_in, names_out, ids, _index = _xy(d, c)
    Xf, Yf, keep = S.drop_nonfinite(X, Y)
    # partial correlations of k inputs with Fisher-z intervals need n - k - 2 > 0; the PCC convergence table n >= 5
    need = max(5, Xf.shape[1] + 3)
    if Xf.shape[0] < need:
        raise CampaignError(f"{d}: {Xf.shape[0]} finished runs with finite outputs; the report of {Xf.shape[1]} "
                            f"inputs needs at least {need}")
    notes: list[str] = []
    road_extra = _road_extra(d, c, n_boot, variant_dir, notes)
    if (~keep).any():
        notes.append(f"{int((~keep).sum())} of {keep.size} runs failed or have non-finite outputs and are left "
                     "out of the statistics (listed in failures.csv / metrics.csv).")
    a = analyse(Xf, Yf, names_in, names_out, n_boot=n_boot, seed=0)
    rep = d / "report" if out is None else Path(out)
    ob = overall_bootstrap(Xf, Yf, names_in, B=n_boot, seed=0)
    write_tables(rep / "tables", {**a.tables(), "overall_bootstrap": ob, **road_extra})
    th, window = _time_history(d, c, [i for i, k in zip(ids, keep) if k])
    sob, conv = _sobol_part(d, sobol_dir, rep, notes)
    if c:
        notes.insert(0, _campaign_note(c))
    units = {nm: (c.parameters[nm].unit if c and nm in c.parameters else "") for nm in names_in}
    name = c.name if c else d.name
    html = build_report(rep / "report.html", Xf, Yf, names_in, names_out, units=units,
                        campaign_text=c.text if c else None, campaign_name=name, seeds={"design": c.seed} if c else {},
                        n_boot=n_boot, time_history=th, window=window, sobol=sob, sobol_conv=conv, notes=notes,
                        analysis=a, title=f"Sensitivity analysis: {name}",
                        extra_tables=[ob, *road_extra.values()], overall=ob,
                        design={"sampler": c.sampler, "N (design size)": c.n} if c else {},
                        live_summary=_live_summary_link(rep, live_summary), roads=c.roads if c else 1)
    if verbose:
        _log_rankings(log, a, ob, road_extra, names_in)
    else:
        log(f"tables: {rep / 'tables'} (.csv, .md; --verbose prints the rankings here)")
    return html


def _road_extra(d: Path, c: Campaign | None, n_boot: int, variant_dir: str | Path | None,
                notes: list[str]) -> dict:
    """The road-realisation tables (and the variant's difference per cell); a note when R > 1."""
    from .roads import road_tables, variant_table

    roads = road_tables(d, B=n_boot, seed=0)
    extra = {"pcc_roads": roads.to_table(), "overall_roads": roads.ranking_table(),
             "paper_compare_roads": P.compare_roads(roads)}
    if variant_dir is not None:
        vc = load_dir_campaign(Path(variant_dir))
        extra["variant_compare"] = variant_table(roads, road_tables(variant_dir, B=n_boot, seed=0),
                                                 c.name if c else d.name, vc.name if vc else str(variant_dir))
    if roads.roads > 1:
        notes.append(f"Road realisations: the campaign ran the same design on R = {roads.roads} independent roads "
                     "(common random numbers within a road). The single-road tables below are those of road 1; "
                     "the road-realisation tables (mean PCC over roads, SD and min-max across roads beside the "
                     "one-road Fisher CI, the Overall ranking per road and bootstrap) are at the end.")
    return extra


def _time_history(d: Path, c: Campaign | None, ok_ids: Sequence[str]):
    """Fig 7: the first finished run's time histories from its bag, as ((t [s], {channel: array}), analysis
    window (t0, t1) [s]); (None, None) when there is no such run or its bag cannot be read (the report then has no
    Fig 7 panel)."""
    if not ok_ids:
        return None, None
    try:
        r = read_run(d / "runs" / ok_ids[0], {}, c.transient if c else None, TIME_HISTORY_CHANNELS)
    except Exception:  # any unreadable bag: the report is still made, without the panel
        return None, None
    if "streams" not in r or len(r["streams"]) <= 1:
        return None, None
    s = dict(r["streams"])
    t = s.pop("t")
    return (t, s), (float(r["metrics"].get("window_t0_s", t[0])), float(t[-1]))


def _sobol_part(d: Path, sobol_dir: str | Path | None, rep: Path, notes: list[str]):
    """(SobolResult, SobolConvergence) of ``sobol_dir`` (or DIR/sobol when it has metrics.csv), their tables
    written; (None, None) and a note saying why when they cannot be made."""
    from .report import write_tables

    sdir = Path(sobol_dir) if sobol_dir else (d / "sobol" if (d / "sobol" / "metrics.csv").exists() else None)
    if sdir is None:
        return None, None
    try:
        sob, conv, sn = sobol_results(sdir)
    except (CampaignError, OSError, ValueError) as exc:
        notes.append(f"Sobol results from {sdir} not included: {exc}")
        return None, None
    notes.extend(sn)
    write_tables(rep / "tables", {"sobol": sob.to_table(), "sobol_convergence": conv.to_table()})
    return sob, conv


def _campaign_note(c: Campaign) -> str:
    """The report's first note: what the campaign ran."""
    return (f"Campaign {c.name}: {c.n_runs} designs × {c.roads} road(s) = {c.n_runs * c.roads} runs, "
            f"sampler {c.sampler}, seed {c.seed}; test "
            f"{c.test.get('profile')} road class {c.test.get('road_class')} at {c.test.get('speed')} m/s, "
            f"model {c.test.get('model')}, posts {c.actuator}, {c.roads} road(s) (seeds {c.road_seeds()}), "
            f"duration {c.test.get('duration')} s, transient {c.transient} s "
            f"discarded (window [{c.transient}, {c.test.get('duration')}] s).")


def _log_rankings(log, a, ob, road_extra: dict, names_in: Sequence[str]) -> None:
    """The ranking tables as plain aligned text, inputs named as the paper does (a, b, c ...)."""
    from .report import paper_renamer, text_table

    rename = paper_renamer(names_in)
    log(text_table(a.importance.to_table(), ".3f"))
    log(text_table(ob, ".3f"))
    for t in road_extra.values():
        if t is not road_extra["pcc_roads"]:
            log(text_table(rename(t), ".3f"))
    if a.agreement is not None:
        log(text_table(rename(a.agreement.to_table()), ".3f"))
