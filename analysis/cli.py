"""Command line of the sensitivity pipeline: ``python -m analysis {campaign,metrics,report,sobol,all}``.

    python -m analysis campaign config/campaigns/paper_table3.yaml -o DIR [--n N] [--seed S] [--workers W]
                                [--scheduler ADDR] [--limit K]
    python -m analysis metrics DIR [--params runs.csv] [--transient T]
    python -m analysis report DIR [--sobol DIR2]
    python -m analysis sobol config/campaigns/sobol.yaml -o DIR2
    python -m analysis all config/campaigns/paper_table3.yaml -o DIR
    python -m analysis unblock BAG OUT     (one message per sample, for dashboards)
    python -m analysis summary BAG [-o DIR] (one test: HTML page, PNGs, summary.json, spectra CSV)
    python -m analysis info BAG            (as ros2 bag info: duration, topics, QoS; test id, status, samples)
    python -m analysis reindex BAG         (rebuild metadata.yaml from the MCAP file, as ros2 bag reindex)

Exit codes: 0 success; 1 finished with failed samples or unreadable bags (reported, the rest processed);
2 invalid input (campaign file, directory).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rig_sim.rig import preflight

from . import paper as P
from .campaign import (
    TIME_HISTORY_CHANNELS,
    Campaign,
    CampaignError,
    collect_metrics,
    load_campaign,
    load_dir_campaign,
    read_metrics_csv,
    read_run,
    run_campaign,
)
from .campaign.collect import LEAD_COLUMNS

__all__ = ["campaign_report", "main", "overall_bootstrap", "sobol_results"]


def _err(msg: str) -> None:
    print(f"analysis: {msg}", file=sys.stderr)


def _load_dir_campaign(d: Path) -> Campaign | None:
    return load_dir_campaign(d)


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
    lut = P.resolve_names(params, P.INPUTS, None)
    ordered = [lut[p] for p in P.INPUTS if p in lut] + [p for p in params if p not in lut.values()]
    outs = list(outputs) if outputs else [P.DEFAULT_OUTPUT_MAP[o] for o in P.OUTPUTS if P.DEFAULT_OUTPUT_MAP[o] in cols]
    X = np.column_stack([cols[p] for p in ordered])
    Y = np.column_stack([cols[o] for o in outs])
    return X, Y, ordered, outs, ids, cols["index"]


def sobol_results(d: Path):
    """(SobolResult, SobolConvergence, notes) from a Sobol campaign directory (metrics.csv in design order)."""
    from .sobol import analyze, convergence

    c = _load_dir_campaign(d)
    if c is None or c.sampler != "saltelli":
        raise CampaignError(f"{d}: not a saltelli campaign directory")
    _header, cols, _ids = read_metrics_csv(d / "metrics.csv")
    idx = cols["index"]
    if idx.size != c.n_runs or not np.array_equal(idx, np.arange(c.n_runs)):
        raise CampaignError(f"{d}: metrics.csv has {idx.size} rows, the Saltelli design {c.n_runs}")
    outs = [P.DEFAULT_OUTPUT_MAP[o] for o in P.OUTPUTS if P.DEFAULT_OUTPUT_MAP[o] in cols]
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
    from .report import analyse, build_report, paper_renamer, text_table, write_tables

    d = Path(d)
    c = _load_dir_campaign(d)
    X, Y, names_in, names_out, ids, _index = _xy(d, c)
    Xf, Yf, keep = S.drop_nonfinite(X, Y)
    # partial correlations of k inputs with Fisher-z intervals need n - k - 2 > 0; the PCC convergence table n >= 5
    need = max(5, Xf.shape[1] + 3)
    if Xf.shape[0] < need:
        raise CampaignError(f"{d}: {Xf.shape[0]} finished runs with finite outputs; the report of {Xf.shape[1]} "
                            f"inputs needs at least {need}")
    notes = []
    from .roads import road_tables, variant_table

    roads = road_tables(d, B=n_boot, seed=0)
    road_extra = {"pcc_roads": roads.to_table(), "overall_roads": roads.ranking_table(),
                  "paper_compare_roads": P.compare_roads(roads)}
    if variant_dir is not None:
        vc = _load_dir_campaign(Path(variant_dir))
        road_extra["variant_compare"] = variant_table(roads, road_tables(variant_dir, B=n_boot, seed=0),
                                                      c.name if c else d.name, vc.name if vc else str(variant_dir))
    if roads.roads > 1:
        notes.append(f"Road realisations: the campaign ran the same design on R = {roads.roads} independent roads "
                     "(common random numbers within a road). The single-road tables below are those of road 1; "
                     "the road-realisation tables (mean PCC over roads, SD and min-max across roads beside the "
                     "one-road Fisher CI, the Overall ranking per road and bootstrap) are at the end.")
    if (~keep).any():
        notes.append(f"{int((~keep).sum())} of {keep.size} runs failed or have non-finite outputs and are left "
                     "out of the statistics (listed in failures.csv / metrics.csv).")
    a = analyse(Xf, Yf, names_in, names_out, n_boot=n_boot, seed=0)
    rep = d / "report" if out is None else Path(out)
    ob = overall_bootstrap(Xf, Yf, names_in, B=n_boot, seed=0)
    write_tables(rep / "tables", {**a.tables(), "overall_bootstrap": ob, **road_extra})
    # Fig 7: one run's time histories, read from its bag
    th = None
    window = None
    ok_ids = [i for i, k in zip(ids, keep) if k]
    if ok_ids:
        try:
            r = read_run(d / "runs" / ok_ids[0], {}, c.transient if c else None, TIME_HISTORY_CHANNELS)
        except Exception:  # fall back to no Fig 7 panel
            r = None
        if r is not None and "streams" in r and len(r["streams"]) > 1:
            s = dict(r["streams"])
            t = s.pop("t")
            th = (t, s)
            window = (float(r["metrics"].get("window_t0_s", t[0])), float(t[-1]))
    sob = conv = None
    sdir = Path(sobol_dir) if sobol_dir else (d / "sobol" if (d / "sobol" / "metrics.csv").exists() else None)
    if sdir is not None:
        try:
            sob, conv, sn = sobol_results(sdir)
            notes.extend(sn)
            write_tables(rep / "tables", {"sobol": sob.to_table(), "sobol_convergence": conv.to_table()})
        except (CampaignError, OSError, ValueError) as exc:
            notes.append(f"Sobol results from {sdir} not included: {exc}")
    units = {nm: (c.parameters[nm].unit if c and nm in c.parameters else "") for nm in names_in}
    seeds = {"design": c.seed} if c else {}
    design = {"sampler": c.sampler, "N (design size)": c.n} if c else {}
    if c:
        notes.insert(0, f"Campaign {c.name}: {c.n_runs} designs × {c.roads} road(s) = {c.n_runs * c.roads} runs, "
                        f"sampler {c.sampler}, seed {c.seed}; test "
                        f"{c.test.get('profile')} road class {c.test.get('road_class')} at {c.test.get('speed')} m/s, "
                        f"model {c.test.get('model')}, posts {c.actuator}, {c.roads} road(s) (seeds {c.road_seeds()}), "
                        f"duration {c.test.get('duration')} s, transient {c.transient} s "
                        f"discarded (window [{c.transient}, {c.test.get('duration')}] s).")
    html = build_report(rep / "report.html", Xf, Yf, names_in, names_out, units=units,
                        campaign_text=c.text if c else None, campaign_name=c.name if c else d.name, seeds=seeds,
                        n_boot=n_boot, time_history=th, window=window, sobol=sob, sobol_conv=conv, notes=notes,
                        analysis=a, title=f"Sensitivity analysis: {c.name if c else d.name}",
                        extra_tables=[ob, *road_extra.values()], overall=ob, design=design,
                        live_summary=_live_summary_link(rep, live_summary), roads=c.roads if c else 1)
    rename = paper_renamer(names_in)  # the paper's a, b, c as this campaign names them
    if not verbose:
        log(f"tables: {rep / 'tables'} (.csv, .md; --verbose prints the rankings here)")
        return html
    log(text_table(a.importance.to_table(), ".3f"))
    log(text_table(ob, ".3f"))
    for t in road_extra.values():
        if t is not road_extra["pcc_roads"]:
            log(text_table(rename(t), ".3f"))
    if a.agreement is not None:
        log(text_table(rename(a.agreement.to_table()), ".3f"))
    return html


# ----------------------------------------------------------------------------------------------------------------------
def _cmd_campaign(args) -> int:
    c = load_campaign(args.campaign, args.n, args.seed, args.roads)
    _check_campaign_size(c)
    _check_scheduler(args.scheduler)
    r = run_campaign(c, args.output, workers=args.workers, scheduler=args.scheduler, limit=args.limit,
                     progress=not args.quiet, run_into_limits=args.run_into_limits)
    print(r.summary())
    if r.failures:
        print(f"{len(r.failures)} failed samples: {Path(args.output) / 'failures.csv'}")
    return 1 if r.failures else 0


def _cmd_metrics(args) -> int:
    m = collect_metrics(args.dir, args.params, workers=args.workers, transient=args.transient,
                        progress=not args.quiet, from_bags=getattr(args, "from_bags", False))
    print(f"{m.csv_path}: {len(m.rows)} rows ({len(m.errors)} unreadable bags) in {m.wall_s:.1f} s"
          + (f"; {m.parquet_path}" if m.parquet_path else ""))
    for p, e in m.errors:
        print(f"  unreadable: {p}: {e}")
    return 1 if m.errors else 0


def _cmd_report(args) -> int:
    html = campaign_report(args.dir, args.sobol, n_boot=args.n_boot, variant_dir=args.variant,
                           live_summary=args.link_summary, verbose=args.verbose)
    print(f"report: {html}")
    return 0


def _cmd_sobol(args) -> int:
    c = load_campaign(args.campaign, args.n, args.seed, args.roads)
    _check_campaign_size(c)
    _check_scheduler(args.scheduler)
    if c.sampler != "saltelli":
        raise CampaignError(f"{args.campaign}: sampler must be saltelli for the sobol command")
    r = run_campaign(c, args.output, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    print(r.summary())
    m = collect_metrics(args.output, workers=args.workers, progress=not args.quiet)
    res, _conv, notes = sobol_results(Path(args.output))
    from .report import write_tables

    write_tables(Path(args.output) / "tables", {"sobol": res.to_table()})
    from .report import text_table

    print(text_table(res.to_table(), ".3f"))
    for n in notes:
        print(n)
    return 1 if (r.failures or m.errors) else 0


def _cmd_all(args) -> int:
    t0 = time.perf_counter()
    rc = _cmd_campaign(args)
    args.dir, args.params, args.transient = args.output, None, None
    rc = max(rc, _cmd_metrics(args))
    html = campaign_report(args.output, args.sobol, n_boot=args.n_boot, live_summary=args.link_summary,
                           verbose=args.verbose)
    print(f"report: {html} ({time.perf_counter() - t0:.1f} s in all)")
    return rc


def _at_least(lo: int):
    """argparse type: an integer >= ``lo`` (the message names the allowed range)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = lo - 1
        if value < lo:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid: allowed an integer >= {lo}")
        return value

    return parse


def _check_campaign_size(c: Campaign) -> None:
    """Refuse a design whose arrays would not fit in memory, before any is made (ParameterError naming --n)."""
    from rig_sim import memory

    # the design (a few float64 copies of n_runs x (k + 1) while it is sampled and scaled) and the metrics
    # (n_runs x roads rows of ~64 float64 columns) are what grows with N
    needed = c.n_runs * 8 * (3 * (len(c.names) + 1) + c.roads * 64)
    memory.check("--n", c.n, needed, "a design size", f" for {c.n_runs} design points x {c.roads} roads")


def _check_scheduler(address: str | None) -> None:
    """A Dask scheduler that does not answer is one line now, not an OSError after distributed's 30 s."""
    if not address:
        return
    import socket
    from urllib.parse import urlsplit

    u = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        with socket.create_connection((u.hostname or "127.0.0.1", u.port or 8786), timeout=5.0):
            pass
    except (OSError, ValueError) as exc:
        raise CampaignError(f"--scheduler {address}: no Dask scheduler answers there "
                            f"({getattr(exc, 'strerror', None) or exc})") from None


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m analysis", description="Monte Carlo sensitivity campaigns of the "
                                 "Macpherson corner: campaign -> bags -> metrics -> PCC report.")
    sub = ap.add_subparsers(dest="cmd", required=True)

    def run_opts(p, out_required=True):
        p.add_argument("campaign", help="campaign YAML (config/campaigns/paper_table3.yaml)")
        p.add_argument("-o", "--output", required=out_required, help="campaign directory (created; resumed)")
        p.add_argument("--n", type=_at_least(1), default=None, help="override N")
        p.add_argument("--seed", type=_at_least(0), default=None, help="override the design seed")
        p.add_argument("--roads", type=_at_least(1), default=None, help="override R, the road realisations")
        p.add_argument("--workers", type=_at_least(0), default=None, help="local processes (default: all cores; "
                       "0: in this process)")
        p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786) instead")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)

    p = sub.add_parser("campaign", help="run (or resume) a campaign: one bag per sample")
    run_opts(p)
    p.add_argument("--limit", type=_at_least(0), default=None, help="only samples with index < LIMIT")
    p.set_defaults(fn=_cmd_campaign)
    p = sub.add_parser("metrics", help="metrics.csv from every bag under DIR/runs")
    p.add_argument("dir")
    p.add_argument("--params", default=None, help="CSV of run_id + parameters for bags without metadata")
    p.add_argument("--transient", type=float, default=None, help="seconds discarded (default: the campaign's)")
    p.add_argument("--from-bags", action="store_true", help="re-read every kept bag instead of the rows the "
                   "campaign workers read from the bags")
    p.add_argument("--workers", type=_at_least(0), default=None)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(fn=_cmd_metrics)
    p = sub.add_parser("report", help="PCC tables (paper Table 4 layout), figures and one HTML report")
    p.add_argument("dir")
    p.add_argument("--sobol", default=None, help="a Sobol campaign directory to include")
    p.add_argument("--n-boot", type=_at_least(1), default=1000, help="bootstrap resamples for SRC/SRRC CIs")
    p.add_argument("--variant", default=None, help="a campaign directory of the same design and roads (e.g. servo "
                   "posts) whose PCC difference the report shows")
    p.add_argument("--link-summary", default=None, metavar="HTML",
                   help="a test summary page (python -m analysis summary) to link from the report")
    p.add_argument("--verbose", action="store_true", help="print the ranking tables on the terminal too")
    p.set_defaults(fn=_cmd_report)
    p = sub.add_parser("sobol", help="Sobol indices on their own Saltelli design")
    run_opts(p)
    p.set_defaults(fn=_cmd_sobol)
    p = sub.add_parser("unblock", help="rewrite a bag with one message per sample (for Foxglove / PlotJuggler)")
    p.add_argument("src", help="bag directory or .mcap file")
    p.add_argument("dst", help="bag directory to create")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(fn=_cmd_unblock)
    p = sub.add_parser("summary", help="one test's summary page from its bag: statistics, PSDs, transmissibility, "
                       "ISO 2631-1 comfort, step metrics (HTML + PNG + summary.json + CSV)")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-o", "--output", default=None, help="output directory (default <BAG>_summary)")
    p.set_defaults(fn=_cmd_summary)
    from .export import add_parser as add_export_parser  # python -m analysis export BAG --to rsp|mf4|csv
    add_export_parser(sub)
    from .info import add_parser as add_info_parser  # python -m analysis info BAG (as ros2 bag info)
    add_info_parser(sub)
    p = sub.add_parser("reindex", help="rebuild a bag's metadata.yaml from its MCAP file (as ros2 bag reindex)")
    p.add_argument("bag", help="bag directory")
    p.set_defaults(fn=_cmd_reindex)
    p = sub.add_parser("all", help="campaign -> metrics -> report")
    run_opts(p)
    p.add_argument("--limit", type=_at_least(0), default=None)
    p.add_argument("--sobol", default=None)
    p.add_argument("--n-boot", type=_at_least(1), default=1000)
    p.add_argument("--link-summary", default=None, metavar="HTML",
                   help="a test summary page (python -m analysis summary) to link from the report")
    p.add_argument("--verbose", action="store_true", help="print the ranking tables on the terminal too")
    p.set_defaults(fn=_cmd_all)
    return ap


def _cmd_summary(args: argparse.Namespace) -> int:
    from .summary import cmd_summary

    return cmd_summary(args)


def _cmd_unblock(args: argparse.Namespace) -> int:
    from rig_sim.bag import BagError, BagExistsError

    from .unblock import unblock

    try:
        counts = unblock(args.src, args.dst, overwrite=args.overwrite)
    except (BagError, BagExistsError) as exc:  # nothing was written
        _err(f"unblock: {exc}; no output written")
        return 2
    for topic, n in counts.items():
        print(f"{topic}: {'not copied (type unknown here)' if n < 0 else f'{n} messages'}")
    print(f"wrote {args.dst}")
    return 0


def _cmd_reindex(args: argparse.Namespace) -> int:
    from rig_sim.bag.reindex import reindex

    meta = reindex(args.bag)
    topics = ", ".join(f"{t['topic_metadata']['name']} {t['message_count']}" for t in meta["topics_with_message_count"])
    print(f"{Path(args.bag) / 'metadata.yaml'}: {meta['message_count']} messages ({topics or 'no topics'})")
    return 0


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as the user reads it: one line, no internal file:line or source line."""
    return f"analysis: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    import yaml

    from rig_sim.bag.errors import BagError
    from rig_sim.errors import ParameterError

    args = _parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning
    try:
        return int(args.fn(args))
    except (CampaignError, ParameterError, BagError) as exc:
        _err(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        return 2
    except OSError as exc:  # a missing / unreadable / read-only path, a symlink loop, no space
        _err(f"{exc.filename}: {exc.strerror}" if exc.filename and exc.strerror else str(exc))
        return 2
    except yaml.YAMLError as exc:
        _err(f"not valid YAML: {str(exc).splitlines()[0]}")
        return 2
