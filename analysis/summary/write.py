"""Writing the one-test summary's files (page, PNGs, summary.json, spectra CSVs) and its command,
``python -m analysis summary BAG [-o DIR]``; :func:`run_after_test` is the hook of session / batch / cli run."""

from __future__ import annotations

import csv
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rig_sim.bag import BagError

from .. import spectra as SP
from .compute import summarize
from .figures import all_figures
from .page import render_html
from .result import TestSummary
from .text import text_report

__all__ = ["cmd_summary", "default_output", "main", "run_after_test", "save_summary", "write_summary"]


def _write_csvs(s: TestSummary, out: Path) -> None:
    psds = s.arrays["psd"]
    if psds:
        f = next(iter(psds.values()))[0]
        with (out / "psd.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["f_Hz"] + [f"{k} [{u}]" for k, (_, _, u) in psds.items()])
            for i in range(f.size):
                w.writerow([repr(float(f[i]))] + [repr(float(v[1][i])) for v in psds.values()])
    frfs: dict[str, SP.Frf] = s.arrays["frf"]
    if frfs:
        f = next(iter(frfs.values())).f
        with (out / "transmissibility.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            hdr = ["f_Hz"]
            for k in frfs:
                hdr += [f"{k} |H| [-]", f"{k} phase [deg]", f"{k} coherence [-]", f"{k} valid"]
            w.writerow(hdr)
            cols = []
            for fr in frfs.values():
                cols += [fr.magnitude, fr.phase_deg, fr.coherence_at(fr.f), fr.valid.astype(int)]
            for i in range(f.size):
                w.writerow([repr(float(f[i]))] + [repr(float(c[i])) if c.dtype.kind == "f" else str(int(c[i]))
                                                  for c in cols])


def default_output(bag_path: str | Path) -> Path:
    """``<bag>_summary`` next to the bag directory (or .mcap file)."""
    bp = Path(bag_path)
    return bp.parent / f"{bp.name.removesuffix('.mcap')}_summary"


def save_summary(s: TestSummary, out_dir: str | Path) -> Path:
    """Write the page, PNGs, summary.json and the spectra CSVs of ``s`` into ``out_dir``; return the HTML path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = all_figures(s)
    for name, (png, _alt) in figs.items():
        (out / f"{name}.png").write_bytes(png)
    (out / "summary.json").write_text(json.dumps(s.to_dict(), indent=2, ensure_ascii=False), encoding="utf-8")
    _write_csvs(s, out)
    page = out / "summary.html"
    page.write_text(render_html(s, figs), encoding="utf-8")
    return page


def write_summary(bag_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """Summarise ``bag_path`` into ``out_dir`` (default :func:`default_output`); return the HTML path."""
    return save_summary(summarize(bag_path), out_dir or default_output(bag_path))


def run_after_test(bag_path: str | Path, out_dir: str | Path | None = None,
                   log: Callable[[str], Any] = print) -> Path | None:
    """Summarise a bag just written by session / batch / cli run: print the page's path, never raise (a failed
    summary is reported in one line and leaves the test's own result alone)."""
    try:
        page = write_summary(bag_path, out_dir)
    except (BagError, OSError, ValueError) as exc:
        log(f"summary: not written: {exc}")
        return None
    log(f"summary: {page}")
    return page


def main(argv: list[str] | None = None) -> int:
    """``python -m analysis summary BAG [-o DIR]`` (also reachable through analysis.cli)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m analysis summary", description="One test's summary page from its bag.")
    ap.add_argument("bag")
    ap.add_argument("-o", "--output", default=None)
    args = ap.parse_args(argv)
    return cmd_summary(args)


def cmd_summary(args: Any) -> int:
    """The subcommand: write the page, print the plain-text summary and the page's path."""
    try:
        s = summarize(args.bag)
        page = save_summary(s, args.output or default_output(args.bag))
    except BagError as exc:
        print(f"analysis summary: {exc}", file=sys.stderr)
        return 2
    print(text_report(s))
    print(f"summary: {page}")
    return 0
