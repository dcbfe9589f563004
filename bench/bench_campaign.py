"""Wall time of whole sensitivity campaigns, end to end, split by phase: the paper protocol
(``config/campaigns/paper_table3.yaml``: N = 1000 LHS samples of Table 3 on R = 5 class C roads, 33 s each with
a 3 s transient, ideal posts, lean bags) and the former single-road 10 s protocol
(``paper_table3_r1_10s.yaml``), one after the other in the same run.

Phases: campaign (the workers simulate a (chunk, road) with ``run_batch``, write each run's bag, read it back for
its metrics and delete it unless kept -- one parallel phase; the per-worker sums of its three parts are printed
and the wall time is split in their proportion), collect (parts -> metrics.csv), statistics (PCC, Spearman,
PRCC, SRC/SRRC with B = 1000, road-realisation tables), report (figures, HTML). Also the bytes of bags written
and left on disk.

Run: ``python bench/bench_campaign.py [--n 1000] [--workers W] [--only paper|old] [--out DIR] [--keep]``.
Targets (docs/performance.md, "Campaign end to end"): paper protocol <= 90 s, former protocol <= 15 s on 2 cores.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.campaign import collect_metrics, load_campaign, run_campaign  # noqa: E402

PROTOCOLS = {
    "paper": (ROOT / "config" / "campaigns" / "paper_table3.yaml", 90.0),
    "old": (ROOT / "config" / "campaigns" / "paper_table3_r1_10s.yaml", 15.0),
}


def _du(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def bench(name: str, n: int, workers: int | None, out: Path) -> list[tuple[str, float, str]]:
    """One protocol end to end into ``out``; returns (phase, wall [s], note) rows."""
    from analysis.cli import campaign_report

    path, target = PROTOCOLS[name]
    c = load_campaign(path, n=n)
    spec = c.spec()
    if out.exists():
        shutil.rmtree(out)
    print(f"\n== {name}: {c.name}: N = {c.n_runs} x R = {c.roads} roads, {c.sampler}, chunk {c.chunk}; {spec.profile} "
          f"class {spec.road_class} at {spec.speed} m/s, {spec.duration} s at {1 / spec.sample_period:.0f} Hz, "
          f"transient {c.transient} s, posts {c.actuator}; bags: record {c.record}, keep {c.keep_bags}, "
          f"{c.block_size}-sample blocks, {c.compression}; out {out}")
    t0 = time.perf_counter()
    r = run_campaign(c, out, workers=workers, progress=False)
    t1 = time.perf_counter()
    m = collect_metrics(out, workers=workers, progress=False)
    t2 = time.perf_counter()
    campaign_report(out, log=lambda s: None)
    t3 = time.perf_counter()
    parts = r.simulate_s + r.write_s + r.metrics_s
    wall = t1 - t0
    steps = r.n_runs * spec.n_samples
    print(r.summary())
    print(f"{len(m.rows)} metric rows, {len(m.errors)} unreadable bags; bags written {r.bag_bytes / 1e6:.0f} MB, "
          f"left on disk {_du(out / 'runs') / 1e6:.0f} MB; whole directory {_du(out) / 1e6:.0f} MB; "
          f"{steps:.3g} sample-steps ({steps / max(wall * r.simulate_s / max(parts, 1e-9), 1e-9):.3g} per s of "
          "the simulate share)")
    return [
        (f"{name}: campaign (parallel)", wall, f"per-worker sums over {len(r.workers)} workers: simulate "
         f"{r.simulate_s:.1f} s, write {r.write_s:.1f} s, read back + metrics {r.metrics_s:.1f} s"),
        ("  of which simulate (est.)", wall * r.simulate_s / max(parts, 1e-9), "run_batch"),
        ("  of which write bags (est.)", wall * r.write_s / max(parts, 1e-9), "write_run_bag"),
        ("  of which read + metrics (est.)", wall * r.metrics_s / max(parts, 1e-9), "reader + metrics_row"),
        (f"{name}: collect", t2 - t1, "parts -> metrics.csv"),
        (f"{name}: statistics + report", t3 - t2, "PCC ... SRRC (B = 1000), road tables, figures, HTML"),
        (f"{name}: total", t3 - t0, f"target <= {target:.0f} s"),
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a table of phase wall times [s]."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--only", choices=sorted(PROTOCOLS), default=None)
    ap.add_argument("--out", default=None, help="parent directory (default: a temporary one, removed)")
    ap.add_argument("--keep", action="store_true", help="keep the campaign directories")
    args = ap.parse_args(argv)
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    rows = []
    for name in ([args.only] if args.only else ["old", "paper"]):
        rows += bench(name, args.n, args.workers, base / name)
    print(f"\n{'phase':34s} {'wall [s]':>9s}  note")
    for name, t, note in rows:
        print(f"{name:34s} {t:9.1f}  {note}")
    if not args.out and not args.keep:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
