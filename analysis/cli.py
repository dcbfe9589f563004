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
from collections.abc import Sequence
from pathlib import Path

from rig_sim.rig import preflight

from .campaign import Campaign, CampaignError, collect_metrics, load_campaign, run_campaign
from .campaign_report import campaign_report, sobol_results

__all__ = ["main"]


def _err(msg: str) -> None:
    print(f"analysis: {msg}", file=sys.stderr)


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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    import yaml

    from rig_sim.bag.errors import BagError, one_line_warnings
    from rig_sim.errors import ParameterError

    args = _parser().parse_args(argv)
    one_line_warnings("analysis")  # a warning as the user reads it: one line, no internal file:line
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
