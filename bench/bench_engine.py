"""Benchmark of the compiled engine: prints every engine figure of docs/performance.md in one run (not a test).

    cd /work/main && source tools/env.sh && python bench/bench_engine.py [--duration 10] [--quick]

Figures (the machine is shared: each figure is the best of the interleaved repeats, given both per wall-clock
second and per CPU second of this process -- the CPU figure is what one core does when it is not shared):

* ``run_batch`` sample-steps/s (one sample-step = one 1 ms RK4 step of one parameter set, outputs included) of
  the corner (paper Table 3 style: ks, cs, kt, ms varied) and the full vehicle (mass, inertia, front/rear
  rates varied) at N = 1, 100, 1000, 4000 sets x ``--duration`` s of ISO road, 1 and 2 threads (interleaved),
  storing two channels; the peak RSS of a corner and a full-vehicle N = 4000 run, bytes per set-sample;
* the live ``Simulator`` (both models) in us/sample at blocks of 1, 50 and 1000 samples;
* the slow baseline: a per-sample ``scipy.integrate.solve_ivp`` loop (RK45, rtol 1e-6, atol 1e-9, the input
  linear within each sample, as the engine's) on the same corner model and road, its sample-steps/s, and the
  RMS difference of the outputs (zs_ddot, d, tyre_force) between it and the kernel, in % of the output's RMS;
* the ratios (batch / solve_ivp, 2 threads / 1 thread, batch per set-sample / live) and the cold compile time
  of all kernels (``python -m rig_sim.engine.warm --cold``);
* before timing each N, the result memory is touched once (:func:`first_touch`: on this VM the host backs a
  page on its first use, ~2 s per GB, a cost of the VM and not of the engine); its cost is printed for N = 4000.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rig_sim.engine import Simulator, run_batch
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track

VEHICLE = load_vehicle()
SIZES = (1, 100, 1000, 4000)
CORNER_CHANNELS = ("zs_ddot", "d")
FULL_CHANNELS = ("acc_cg", "disp_strut_fl")


def _spec(model: str, duration: float) -> TestSpec:
    return TestSpec(profile="iso_shaping", model=model, duration=duration, seed=7)


def corner_sets(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    f = VEHICLE.front
    return [f.replace(ks=float(f.ks * rng.uniform(0.8, 1.2)), cs=float(f.cs * rng.uniform(0.8, 1.2)),
                      kt=float(f.kt * rng.uniform(0.8, 1.2)), ms=float(f.ms * rng.uniform(0.8, 1.2)))
            for _ in range(n)]


def vehicle_sets(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    v = VEHICLE
    return [v.replace(mass=float(v.mass * rng.uniform(0.9, 1.1)),
                      inertia_pitch=float(v.inertia_pitch * rng.uniform(0.8, 1.2)),
                      front=v.front.replace(ks=float(v.front.ks * rng.uniform(0.8, 1.2))),
                      rear=v.rear.replace(cs=float(v.rear.cs * rng.uniform(0.8, 1.2)))) for _ in range(n)]


def _timed(fn) -> tuple[float, float]:
    global _last_sys
    w0, c0, s0 = time.perf_counter(), time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_stime
    fn()
    _last_sys = resource.getrusage(resource.RUSAGE_SELF).ru_stime - s0
    return time.perf_counter() - w0, time.process_time() - c0


_last_sys = 0.0  # system CPU time [s] of the last _timed call (page faults of the result arrays, thread start)


def first_touch(nbytes: int, label: str = "") -> tuple[float, float]:
    """(wall, system CPU) [s] of allocating and writing ``nbytes`` once, then again (best of 2 after the first):
    on this VM (firecracker, freed pages handed back to the host within seconds) memory the process has not
    used yet is backed by the host on first touch, ~1.2-1.4 s of system time per 640 MB vs ~0.07 s right after
    a reuse. ``bench_batch`` calls this right before timing each N and prints it for the largest N (``label``);
    a run still pays part of it (its system time is printed with the N = 4000 figures): the VM's cost, in the
    figures, not the engine's."""
    def one() -> tuple[float, float]:
        s0, w0 = resource.getrusage(resource.RUSAGE_SELF).ru_stime, time.perf_counter()
        a = np.empty(nbytes // 8)
        a.fill(1.0)
        del a
        return time.perf_counter() - w0, resource.getrusage(resource.RUSAGE_SELF).ru_stime - s0

    first = one()
    again = min(one(), one())
    if label:
        print(f"  ({label}: first touch of {nbytes / 1e6:.0f} MB of fresh memory {first[0]:.2f} s wall "
              f"({first[1]:.2f} s system), once backed {again[0]:.2f} s ({again[1]:.2f} s system); done before "
              f"timing)")
    return first


def bench_batch(model: str, duration: float, sizes, repeat: int) -> dict:
    """{(N, threads): (wall rate, cpu-per-core rate)} [sample-steps/s], 1 and 2 threads interleaved."""
    spec = _spec(model, duration)
    n = spec.n_samples
    out = {}
    for N in sizes:
        sets = corner_sets(N) if model == "corner" else vehicle_sets(N)

        def call(th: int, sets=sets) -> None:
            if model == "corner":
                run_batch(spec, sets, VEHICLE, chunk=250, channels=CORNER_CHANNELS, threads=th)
            else:
                run_batch(spec, None, chunk=250, vehicles=sets, channels=FULL_CHANNELS, threads=th)

        best = {1: (0.0, 0.0), 2: (0.0, 0.0)}
        reps = repeat if N * n <= 1e7 else 1
        first_touch(N * n * 8 * len(CORNER_CHANNELS if model == "corner" else FULL_CHANNELS),
                    f"result memory of N={N}" if N == sizes[-1] else "")
        sys_s = {1: 0.0, 2: 0.0}
        for _ in range(reps):
            for th in (1, 2):
                wall, cpu = _timed(lambda th=th, call=call: call(th))
                steps = N * (n - 1)
                if steps / wall > best[th][0]:
                    sys_s[th] = _last_sys
                best[th] = (max(best[th][0], steps / wall), max(best[th][1], th * steps / cpu))
        for th in (1, 2):
            out[(N, th)] = best[th]
            print(f"  {model:<12s} N={N:<5d} threads={th}: {best[th][0]:10.3e} sample-steps/s wall, "
                  f"{best[th][1]:10.3e} per CPU-second x threads"
                  + (f" (system time of the run {sys_s[th]:.2f} s)" if N == sizes[-1] else ""))
    return out


def peak_rss(model: str, duration: float, N: int) -> tuple[float, int]:
    """(peak RSS [MB], bytes per set-sample) of one N-set batch in a fresh process."""
    root = str(Path(__file__).resolve().parents[1])
    code = (
        f"import resource, sys; sys.path.insert(0, {root!r})\n"
        "from bench.bench_engine import _spec, corner_sets, vehicle_sets, VEHICLE, CORNER_CHANNELS, FULL_CHANNELS\n"
        "from rig_sim.engine import run_batch\n"
        f"spec = _spec({model!r}, {duration!r})\n"
        f"if {model!r} == 'corner':\n"
        f"    b = run_batch(spec, corner_sets({N}), VEHICLE, chunk=250, channels=CORNER_CHANNELS, threads=2)\n"
        "else:\n"
        f"    b = run_batch(spec, None, vehicles=vehicle_sets({N}), chunk=250, channels=FULL_CHANNELS, threads=2)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, b.bytes_per_set_sample)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    kb, per = out.stdout.split()
    return int(kb) / 1024.0, int(per)


def bench_live(n: int, repeat: int) -> dict:
    """{(model, block): us/sample (wall, cpu)} of Simulator.step_block."""
    tr = command_track(TestSpec(profile="iso_psd", duration=(n - 1) * 0.001, start_delay=0.0, seed=0,
                                parameters_yaml="taper: 0.2"), VEHICLE)
    t, zr = tr.t, tr.displacement
    out = {}
    for model in ("full_vehicle", "corner"):
        sim = Simulator(VEHICLE, model=model)
        for b in (1, 50, 1000):
            m = n if b > 1 else min(n, 1000)

            def run(b=b, m=m, sim=sim):
                sim.reset()
                for i in range(0, m, b):
                    sim.step_block(t[i:i + b], zr[:, i:i + b])

            best = (1e9, 1e9)
            for _ in range(repeat):
                wall, cpu = _timed(run)
                best = (min(best[0], wall / m * 1e6), min(best[1], cpu / m * 1e6))
            out[(model, b)] = best
            print(f"  Simulator {model:<12s} block {b:<5d}: {best[0]:8.2f} us/sample wall, {best[1]:8.2f} CPU")
    return out


def bench_solve_ivp(duration: float) -> tuple[float, float, dict]:
    """(wall rate, cpu rate) [sample-steps/s] of the per-sample solve_ivp loop on the corner, and the RMS output
    difference [%] kernel vs solve_ivp per output."""
    from scipy.integrate import solve_ivp

    spec = _spec("corner", duration)
    p = corner_sets(1)[0]
    kernel = run_batch(spec, [p], VEHICLE, channels=("zs_ddot", "d", "tyre_force"))
    zr, t = kernel.post[0], kernel.t
    c = MacphersonCorner(p, VEHICLE.kinematics)
    dt = spec.sample_period
    X = np.zeros((4, t.size))

    def loop() -> None:
        x = np.zeros(4)
        for k in range(1, t.size):
            z0, z1, t0 = zr[k - 1], zr[k], t[k - 1]

            def f(s, y, z0=z0, z1=z1, t0=t0):
                return c.derivatives(y, float(z0 + (s - t0) / dt * (z1 - z0)))

            sol = solve_ivp(f, (t0, t[k]), x, method="RK45", rtol=1e-6, atol=1e-9)
            x = sol.y[:, -1]
            X[:, k] = x

    wall, cpu = _timed(loop)
    o = c.outputs(X, zr)
    diff = {}
    for name in ("zs_ddot", "d", "tyre_force"):
        ref = kernel.outputs[name][0]
        diff[name] = 100.0 * float(np.sqrt(np.mean((o[name] - ref) ** 2)) / np.sqrt(np.mean(ref**2)))
    steps = t.size - 1
    return steps / wall, steps / cpu, diff


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="test length [s] of the batch runs")
    ap.add_argument("--repeat", type=int, default=2, help="interleaved repeats (runs > 1e7 sample-steps: 1)")
    ap.add_argument("--ivp-duration", type=float, default=2.0, help="length [s] of the solve_ivp baseline")
    ap.add_argument("--quick", action="store_true", help="N = 1, 100, 1000 only, 2 s tests")
    a = ap.parse_args()
    sizes = SIZES[:3] if a.quick else SIZES
    if a.quick:
        a.duration = 2.0
    a.ivp_duration = max(a.ivp_duration, 1.0)  # the road starts after the 0.5 s start delay
    print(f"load average at start: {os.getloadavg()}  (2 cores; wall figures drop with the load)")
    w0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "rig_sim.engine.warm", "--cold", "--quiet"], capture_output=True,
                         text=True, check=True, cwd=Path(__file__).resolve().parents[1])
    cold_wall, cold_cpu = (float(v) for v in out.stdout.split())
    print(f"cold compile of all kernels: {cold_wall:.1f} s wall, {cold_cpu:.1f} s CPU (goal <= 15 s)")
    print(f"corner batch ({a.duration:g} s of ISO road, channels {CORNER_CHANNELS}):")
    cb = bench_batch("corner", a.duration, sizes, a.repeat)
    print(f"full-vehicle batch ({a.duration:g} s, channels {FULL_CHANNELS}):")
    fb = bench_batch("full_vehicle", a.duration, sizes, a.repeat)
    Nmax = sizes[-1]
    for model in ("corner", "full_vehicle"):
        mb, per = peak_rss(model, a.duration, Nmax)
        print(f"peak RSS {model} N={Nmax} x {a.duration:g} s: {mb:.0f} MB; {per} B per set-sample stored "
              f"(8 per channel)")
    print("live Simulator:")
    live = bench_live(5000, 3)
    print(f"solve_ivp RK45 (rtol 1e-6, atol 1e-9) per-sample loop, corner, {a.ivp_duration:g} s:")
    iw, ic, diff = bench_solve_ivp(a.ivp_duration)
    print(f"  {iw:10.3e} sample-steps/s wall, {ic:10.3e} per CPU-second; RMS output difference vs kernel: "
          + ", ".join(f"{k} {v:.2e} %" for k, v in diff.items()))
    print("ratios:")
    c1, c2 = cb[(Nmax, 1)], cb[(Nmax, 2)]
    print(f"  corner batch N={Nmax} / solve_ivp loop: {c1[0] / iw:8.0f}x (1 thread), {c2[0] / iw:8.0f}x "
          f"(2 threads) wall; {c1[1] / ic:8.0f}x per CPU-second")
    print(f"  2 threads / 1 thread, wall: corner {c2[0] / c1[0]:.2f}, full vehicle "
          f"{fb[(Nmax, 2)][0] / fb[(Nmax, 1)][0]:.2f}")
    lw = live[("full_vehicle", 50)]
    print(f"  full vehicle, batch (1 thread) vs live block 50, per sample: "
          f"{1e6 / fb[(Nmax, 1)][0]:.2f} vs {lw[0]:.2f} us wall")
    print("targets: corner batch >= 1e7 (2 threads), >= 7e6 (1 thread); full vehicle >= 1.5e6; live full "
          "vehicle <= 3 us/sample at block 50")
    print(f"  corner 2 threads {c2[0]:.3e} wall ({c2[1]:.3e} per CPU-s x 2); 1 thread {c1[0]:.3e} wall "
          f"({c1[1]:.3e} per CPU-s); full vehicle 2 threads {fb[(Nmax, 2)][0]:.3e} wall "
          f"({fb[(Nmax, 2)][1]:.3e}); live {lw[0]:.2f} us wall ({lw[1]:.2f} CPU)")
    print(f"load average at end: {os.getloadavg()}; bench {time.perf_counter() - w0:.0f} s; "
          f"peak RSS of this process {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
