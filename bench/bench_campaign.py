"""Wall time of a whole sensitivity campaign, split into simulate / write / read+metrics / statistics (+ report).

Default: the paper campaign (config/campaigns/paper_table3.yaml: N = 1000 LHS samples of Table 3, 10 s class C
road at 20 m/s, corner model, 2 s transient) on every core. Simulation and bag writing run in the same worker
processes (each worker simulates a chunk with ``run_batch`` and writes its bags), so their wall time is one
phase; the per-worker sums of the two are printed beside it.

Run: ``python bench/bench_campaign.py [--n 1000] [--workers W] [--chunk C] [--out DIR] [--keep] [--report]``.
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

from analysis import stats as S  # noqa: E402
from analysis.campaign import collect_metrics, load_campaign, run_campaign  # noqa: E402
from analysis.cli import _xy, campaign_report  # noqa: E402
from analysis.report import analyse  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a table of phase wall times [s]."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "config" / "campaigns" / "paper_table3.yaml"))
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--chunk", type=int, default=None, help="override the campaign's chunk (sets per run_batch)")
    ap.add_argument("--out", default=None, help="campaign directory (default: a temporary one, removed)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    ap.add_argument("--report", action="store_true", help="also time the HTML report (figures)")
    args = ap.parse_args(argv)
    c = load_campaign(args.campaign, n=args.n)
    if args.chunk:
        c.chunk = args.chunk
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    if (out / "runs").exists():
        shutil.rmtree(out)
    spec = c.spec()
    print(f"campaign {c.name}: N = {c.n_runs}, {c.sampler}, seed {c.seed}, chunk {c.chunk}; {spec.profile} class "
          f"{spec.road_class} at {spec.speed} m/s, {spec.duration} s at {1 / spec.sample_period:.0f} Hz, transient "
          f"{c.transient} s; bags: {c.block_size}-sample blocks, {c.compression}, topics {c.topics}; out {out}")
    t0 = time.perf_counter()
    r = run_campaign(c, out, workers=args.workers, progress=True)
    t1 = time.perf_counter()
    m = collect_metrics(out, workers=args.workers, progress=True)
    t2 = time.perf_counter()
    X, Y, names_in, names_out, _ids, _index = _xy(out, c)
    Xf, Yf, _keep = S.drop_nonfinite(X, Y)
    analyse(Xf, Yf, names_in, names_out, n_boot=1000, seed=0)
    t3 = time.perf_counter()
    t4 = t3
    if args.report:
        campaign_report(out, log=lambda s: None)
        t4 = time.perf_counter()
    size = sum(p.stat().st_size for p in (out / "runs").rglob("*") if p.is_file())
    nw = len(r.workers)
    print(f"\n{r.summary()}\n{len(m.rows)} metric rows, {len(m.errors)} unreadable bags; bags {size / 1e6:.0f} MB "
          f"({size / max(len(r.written), 1) / 1e6:.2f} MB per run)")
    rows = [
        ("simulate + write (parallel)", t1 - t0,
         f"per-worker sums: simulate {r.simulate_s:.1f} s, write {r.write_s:.1f} s over {nw} workers"),
        ("  of which simulate (est.)", (t1 - t0) * r.simulate_s / max(r.simulate_s + r.write_s, 1e-9), "run_batch"),
        ("  of which write (est.)", (t1 - t0) * r.write_s / max(r.simulate_s + r.write_s, 1e-9), "write_run_bag"),
        ("read + metrics", t2 - t1, "analysis.reader + metrics_row, process pool"),
        ("statistics", t3 - t2, "PCC, Spearman, PRCC, SRC/SRRC (B = 1000), convergence"),
    ]
    if args.report:
        rows.append(("report (figures, HTML)", t4 - t3, "build_report"))
    rows.append(("total", t4 - t0, "target <= 180 s on 2 cores"))
    print(f"\n{'phase':32s} {'wall [s]':>9s}  note")
    for name, t, note in rows:
        print(f"{name:32s} {t:9.1f}  {note}")
    if not args.out and not args.keep:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
