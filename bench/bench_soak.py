"""Soak benchmark (not a test): one long ISO road test through ``session`` (rig + suspension + recorder).

Runs ``session --test config/tests/iso_road.yaml --set duration=<D>`` (real time, 1 kHz, blocks of 50), samples
the resident memory (VmRSS) and CPU time of each node every ``--rss-period`` s, and after the session has
ended reads the bag it wrote and counts, per recorded block stream (/rig/actuator_state, /suspension/sensors,
/suspension/state), the lost samples (indices 0 .. n-1 of the test missing from the bag) and the duplicated
ones (an index written more than once). Prints the figures and whether each target is met:

* 0 lost and 0 duplicated samples on every stream;
* RSS growth of each node <= 5 % from the first sample at least 60 s after the test started to the end
  (a soak shorter than 240 s, for trying the benchmark, takes its baseline a quarter of the way in).

    source tools/env.sh && python bench/bench_soak.py [--duration 1800] [--rss-period 10] [--workdir DIR]
                                                     [--json FILE]

The nodes are the ones on the import path (``python -m rig_sim.apps.session``), so a soak of a given commit
runs from an export of it: ``PYTHONPATH=<export> python <export>/bench/bench_soak.py``. Exit status 0 when every
target is met, 1 when one is not, 2 when the session could not be run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(70 + os.getpid() % 10))

NODES = ("rig", "suspension", "recorder")
BLOCK_TOPICS = ("/rig/actuator_state", "/suspension/sensors", "/suspension/state")
CLK_TCK = os.sysconf("SC_CLK_TCK")
#: the soak's targets (docs/performance.md, "Soak")
RSS_GROWTH_MAX = 0.05
RSS_BASELINE_S = 60.0


@dataclass
class ProcSample:
    """One reading of a node process: wall time since the session started [s], RSS [bytes], CPU [s]."""

    t_s: float
    rss_bytes: int
    cpu_s: float


def rss_bytes(pid: int) -> int | None:
    """Resident set size of ``pid`` [bytes] (VmRSS of /proc/<pid>/status), None once it has exited."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of ``pid`` [s] (/proc/<pid>/stat), None once it has exited."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _node_of(cmdline: list[str]) -> str | None:
    """Which node a command line runs: ``.../lib/rig_sim/<node>`` or ``python -m rig_sim.nodes.<node>_node``."""
    for token in cmdline[1:3]:
        m = re.fullmatch(r"(?:.*/|rig_sim\.nodes\.)(rig|suspension|recorder)(?:_node)?", token)
        if m:
            return m.group(1)
    return None


def node_pids(session_pid: int) -> dict[str, int]:
    """The session's child processes by node name (children found through their parent pid in /proc)."""
    out: dict[str, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            if ppid != session_pid:
                continue
            cmd = (d / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        name = _node_of(cmd)
        if name:
            out[name] = int(d.name)
    return out


@dataclass
class StreamCount:
    """Sample accounting of one block topic of the bag against the test's n samples."""

    topic: str
    messages: int = 0
    rows: int = 0  # samples written, duplicates included
    unique: int = 0
    lost: int = 0  # indices 0 .. n-1 not in the bag
    duplicated: int = 0  # rows - unique
    out_of_range: int = 0  # indices >= n
    recorder_lag_p50_ms: float = float("nan")  # receive (log) time - stamp of the block's last sample
    recorder_lag_p99_ms: float = float("nan")
    recorder_lag_max_ms: float = float("nan")


def count_samples(bag_path: Path) -> tuple[int, str, list[StreamCount], int]:
    """(n samples of the test, final rig state, per-stream counts, test start stamp [ns]) from the bag."""
    sys.path.insert(0, str(ROOT))
    from analysis.reader import open_bag

    with open_bag(bag_path) as bag:
        desc = bag.test_description() or {}
        period = float(desc.get("sample_period", 0.001))
        n = int(round(float(desc.get("duration", 0.0)) / period)) + 1 if desc else 0
        st = desc.get("start_stamp") or {}
        start_ns = int(st.get("sec", 0)) * 1_000_000_000 + int(st.get("nanosec", 0))
        final = "?"
        if "/rig/status" in bag.topics:
            for rec in bag.read_messages(["/rig/status"]):
                final = rec.msg["state_name"]
        counts = []
        for topic in BLOCK_TOPICS:
            sc = StreamCount(topic)
            if topic not in bag.topics:
                sc.lost = n
                counts.append(sc)
                continue
            seen = np.zeros(max(n, 1), dtype=np.int32)
            lags = []
            for rec in bag.read_messages([topic]):
                m = rec.msg
                first, cnt = int(m["first_index"]), int(m["count"])
                sc.messages += 1
                sc.rows += cnt
                lo, hi = min(first, n), min(first + cnt, n)
                seen[lo:hi] += 1
                sc.out_of_range += cnt - (hi - lo)
                stamp = int(m["header"]["stamp"]["sec"]) * 1_000_000_000 + int(m["header"]["stamp"]["nanosec"])
                lags.append((rec.log_time - (stamp + int(round((cnt - 1) * m["sample_period"] * 1e9)))) / 1e6)
            sc.unique = int(np.count_nonzero(seen[:n]))
            sc.lost = n - sc.unique
            sc.duplicated = int(np.sum(seen[:n][seen[:n] > 1] - 1)) + sc.out_of_range
            if lags:
                sc.recorder_lag_p50_ms = float(np.percentile(lags, 50))
                sc.recorder_lag_p99_ms = float(np.percentile(lags, 99))
                sc.recorder_lag_max_ms = float(np.max(lags))
            counts.append(sc)
    return n, final, counts, start_ns


@dataclass
class RssFigures:
    """Memory of one node over the soak: baseline (first sample >= 60 s into the test), end, max [bytes]."""

    node: str
    first_bytes: int = 0
    baseline_bytes: int = 0
    baseline_t_s: float = float("nan")
    end_bytes: int = 0
    max_after_baseline_bytes: int = 0
    growth: float = float("nan")  # end / baseline - 1
    max_growth: float = float("nan")  # max after the baseline / baseline - 1
    cpu_fraction: float = float("nan")  # CPU seconds / wall seconds over the samples


def baseline_s(duration: float) -> float:
    """Time after the test start from which RSS growth is judged [s]: 60 s, or a quarter of a short test."""
    return min(RSS_BASELINE_S, duration / 4.0)


def rss_figures(node: str, samples: list[ProcSample], t_test_start: float, baseline: float) -> RssFigures:
    """Growth figures of one node's samples; the baseline is the first sample >= ``baseline`` s after the test
    start (``t_test_start``, seconds after the session start, as the samples' ``t_s``)."""
    fig = RssFigures(node)
    if not samples:
        return fig
    fig.first_bytes = samples[0].rss_bytes
    after = [s for s in samples if s.t_s >= t_test_start + baseline]
    if after:
        base = after[0]
        fig.baseline_bytes, fig.baseline_t_s = base.rss_bytes, base.t_s
        fig.end_bytes = after[-1].rss_bytes
        fig.max_after_baseline_bytes = max(s.rss_bytes for s in after)
        fig.growth = fig.end_bytes / base.rss_bytes - 1.0
        fig.max_growth = fig.max_after_baseline_bytes / base.rss_bytes - 1.0
    if samples[-1].t_s > samples[0].t_s:
        fig.cpu_fraction = (samples[-1].cpu_s - samples[0].cpu_s) / (samples[-1].t_s - samples[0].t_s)
    return fig


@dataclass
class SoakResult:
    duration_s: float
    commit: str
    session_rc: int | None
    wall_s: float
    test_start_s: float  # wall time of the test start (first RigStatus running/settling) since the session start
    n_expected: int = 0
    final_state: str = "?"
    streams: list[StreamCount] = field(default_factory=list)
    rss: list[RssFigures] = field(default_factory=list)
    rss_series: dict[str, list[ProcSample]] = field(default_factory=dict)
    bag_bytes: int = 0


def _commit() -> str:
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "?"
    return (sha or f"export of {ROOT}") + (" + uncommitted changes" if dirty else "")


def run(duration: float, rss_period: float, workdir: Path, test: Path, commit: str | None = None) -> SoakResult:
    """Run the soak session in ``workdir``; sample the nodes; count the bag's samples."""
    bag = workdir / "soak_bag"
    cmd = [sys.executable, "-m", "rig_sim.apps.session", "--test", str(test), "--set", f"duration={duration:g}",
           "--output", str(bag), "--no-summary"]  # the offline summary of the bag is not part of the live chain
    out = open(workdir / "session.out", "w")
    t0_wall, t0 = time.time(), time.monotonic()
    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=os.environ.copy())
    series: dict[str, list[ProcSample]] = {n: [] for n in NODES}
    pids: dict[str, int] = {}
    next_sample = t0
    deadline = t0 + duration + 180.0
    try:
        while proc.poll() is None:
            now = time.monotonic()
            if now > deadline:
                print(f"bench_soak: session still running {now - t0:.0f} s after its start; stopping it",
                      file=sys.stderr)
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=60)
                break
            if len(pids) < len(NODES):
                pids.update({k: v for k, v in node_pids(proc.pid).items() if k not in pids})
            if now >= next_sample:
                for name, pid in pids.items():
                    rss, cpu = rss_bytes(pid), cpu_seconds(pid)
                    if rss is not None and cpu is not None:
                        series[name].append(ProcSample(now - t0, rss, cpu))
                next_sample += rss_period
            time.sleep(min(0.2, max(0.0, next_sample - time.monotonic())))
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        raise
    finally:
        out.close()
    wall = time.monotonic() - t0
    res = SoakResult(duration, commit or _commit(), proc.returncode, wall, float("nan"))
    res.rss_series = series
    if bag.exists():
        res.bag_bytes = sum(f.stat().st_size for f in bag.iterdir())
        res.n_expected, res.final_state, res.streams, start_ns = count_samples(bag)
        if start_ns > 0:  # the rig's start stamp: wall clock of sample 0
            res.test_start_s = start_ns / 1e9 - t0_wall
    t_start = res.test_start_s if np.isfinite(res.test_start_s) else 0.0
    res.rss = [rss_figures(n, series[n], t_start, baseline_s(duration)) for n in NODES]
    return res


def print_series(res: SoakResult, every_s: float = 60.0) -> None:
    """RSS of each node [MiB] about once a minute of the test: the first sample at or after each whole minute
    (the full 10 s series goes to --json)."""
    print("  RSS [MiB] by test time: " + "  ".join(f"{n:>10}" for n in NODES))
    rows = {n: res.rss_series.get(n, []) for n in NODES}
    t_last = max((s.t_s - res.test_start_s for ss in rows.values() for s in ss), default=-1.0)
    t = 0.0
    while t <= t_last:
        vals = []
        for n in NODES:
            near = next((s for s in rows[n] if s.t_s - res.test_start_s >= t), None)
            vals.append(f"{near.rss_bytes / 2**20:10.1f}" if near else f"{'-':>10}")
        print(f"    {t:7.0f} s           " + "  ".join(vals))
        t += every_s


def report(res: SoakResult) -> bool:
    """Print the figures; return True when every target is met."""
    ok = True
    print(f"soak benchmark: ISO class C road (config/tests/iso_road.yaml), {res.duration_s:.0f} s real time, 1 kHz, "
          f"block 50, rig + suspension + recorder via session; code {res.commit}; {os.cpu_count()} cores")
    print(f"  session    : exit {res.session_rc}, {res.wall_s:.0f} s wall, test started {res.test_start_s:.1f} s "
          f"after the session; rig final state {res.final_state}; bag {res.bag_bytes / 1e6:.0f} MB")
    if res.session_rc != 0 or res.final_state != "finished":
        ok = False
    for sc in res.streams:
        good = sc.lost == 0 and sc.duplicated == 0 and sc.unique == res.n_expected
        ok &= good
        print(f"  {sc.topic:<20}: {sc.unique} of {res.n_expected} samples, lost {sc.lost}, duplicated "
              f"{sc.duplicated} ({sc.messages} messages) {'ok' if good else 'NOT MET'} (target 0 / 0); "
              f"recorder lag p50 {sc.recorder_lag_p50_ms:.1f} ms, p99 {sc.recorder_lag_p99_ms:.1f} ms, "
              f"max {sc.recorder_lag_max_ms:.0f} ms")
    if not res.streams:
        ok = False
        print("  no bag was written")
    for fig in res.rss:
        good = np.isfinite(fig.growth) and fig.growth <= RSS_GROWTH_MAX
        ok &= bool(good)
        at = fig.baseline_t_s - res.test_start_s
        print(f"  RSS {fig.node:<10}: start {fig.first_bytes / 2**20:.1f} MiB, at {at:.0f} s of the test "
              f"{fig.baseline_bytes / 2**20:.1f} MiB, end {fig.end_bytes / 2**20:.1f} MiB -> growth "
              f"{100 * fig.growth:+.2f} % (max {100 * fig.max_growth:+.2f} %) {'ok' if good else 'NOT MET'} "
              f"(target <= {100 * RSS_GROWTH_MAX:.0f} % after {baseline_s(res.duration_s):.0f} s); "
              f"CPU {100 * fig.cpu_fraction:.0f} %")
    print_series(res)
    print(f"  verdict    : {'all targets met' if ok else 'a target is NOT met'}")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=1800.0, help="test length, real time [s] (default 1800)")
    parser.add_argument("--rss-period", type=float, default=10.0, help="memory sampling period [s] (default 10)")
    parser.add_argument("--test", default=str(ROOT / "config" / "tests" / "iso_road.yaml"), help="test YAML")
    parser.add_argument("--workdir", default=None, help="keep the bag and logs here (default: a temporary folder)")
    parser.add_argument("--json", default=None, help="also write every figure and the RSS series to this file")
    parser.add_argument("--commit", default=None,
                        help="label of the code under test in the report (default: git HEAD of this checkout)")
    args = parser.parse_args(argv)
    if 4 * RSS_BASELINE_S > args.duration > 0:
        print(f"bench_soak: a short soak ({args.duration:g} s): RSS growth judged from {baseline_s(args.duration):g} s "
              f"after the test start instead of {RSS_BASELINE_S:.0f} s", file=sys.stderr)
    if args.duration <= 0 or args.rss_period <= 0:
        print("bench_soak: error: --duration and --rss-period must be > 0 s", file=sys.stderr)
        return 2
    tmp = None
    if args.workdir:
        work = Path(args.workdir)
        work.mkdir(parents=True, exist_ok=True)
        if (work / "soak_bag").exists():
            print(f"bench_soak: error: {work / 'soak_bag'} exists; choose an empty --workdir", file=sys.stderr)
            return 2
    else:
        tmp = tempfile.mkdtemp(prefix="bench_soak_")
        work = Path(tmp)
    try:
        res = run(args.duration, args.rss_period, work, Path(args.test), args.commit)
        ok = report(res)
        if args.json:
            Path(args.json).write_text(json.dumps(asdict(res), indent=1, default=float))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
