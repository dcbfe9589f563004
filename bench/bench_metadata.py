"""What the crash-safe metadata.yaml costs a live recorder at 1 kHz (< 2 % of the recorder's CPU).

Runs ``session`` (rig + suspension + recorder over Fast DDS, real time, 1 kHz, blocks of 50) for ``--duration``
seconds on a private ROS domain and reads the recorder's own account at close: how often metadata.yaml was
rewritten (before every chunk its next text, after it the rename), the time that took, and the recorder's whole
CPU time (``time.process_time``). Prints one line per run and the machine's load.

    python bench/bench_metadata.py [--duration 20] [--runs 3] [--domain 140]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINE = re.compile(r"\((\d+) messages.*metadata\.yaml rewritten (\d+) times in ([\d.]+) ms = ([\d.]+) % of the "
                  r"recorder's CPU time \(([\d.]+) s\)")


def one_run(duration: float, domain: int) -> tuple[int, int, float, float, float]:
    """(messages, metadata writes, their time [ms], share of the recorder's CPU [%], recorder CPU [s])."""
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        subprocess.run([sys.executable, "-m", "rig_sim.apps.session", "--test", str(ROOT / "config/tests/sine.yaml"),
                        "--set", f"duration={duration}", "--set", "start_delay=0", "--output", str(bag),
                        "--no-summary"], env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        text = (Path(tmp) / "bag_logs" / "recorder.log").read_text()
    m = LINE.search(text)
    if m is None:
        raise SystemExit(f"bench_metadata: no 'bag closed' line in the recorder's log:\n{text[-2000:]}")
    return int(m[1]), int(m[2]), float(m[3]), float(m[4]), float(m[5])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="test duration [s]")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--domain", type=int, default=140, help="ROS_DOMAIN_ID of the runs (a free one)")
    args = ap.parse_args()
    for k in range(args.runs):
        n, writes, ms, share, cpu = one_run(args.duration, args.domain)
        print(f"run {k + 1}: {args.duration:g} s at 1 kHz, {n} messages; metadata.yaml {writes} writes, {ms:.1f} ms "
              f"= {share:.2f} % of the recorder's {cpu:.2f} s CPU ({ms / max(writes, 1) * 1e3:.0f} us per write)",
              flush=True)
    print("load:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
