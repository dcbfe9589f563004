"""Time waveform replication demo (docs/control.md): prints the figures, asserts nothing.

Target: the full vehicle's response to the ISO class C road test (config/tests/iso_road.yaml: 20 m/s, 20 s,
wheelbase delay), control channels the four strut/shock accelerometers, both string pots and acc_cg.

  A  FRF identified on the same vehicle; 8 runs in the 0.5-30 Hz band
  B  FRF identified on a vehicle with +10 % body mass and pitch/roll inertia and -20 % damper rates (front and
     rear), the iteration run on the nominal vehicle (the one that made the target); 6 runs
  C  stretch: the wider band 0.1-30 Hz with the FRF of A; 8 runs
  D  stretch: 0.1-60 Hz with half-octave cosine edges (one octave would ask for the road's content up to 120 Hz:
     beyond the acceleration limit, printed with the limit notes); 8 runs

  E  0.1-60 Hz with one-octave edges: the acceleration limit scales every drive down; 2 runs
  F  a class D road with discrete events (ISO class D at 10 m/s, a 15 mm bump at 4 s, a 20 mm pothole on the
     left at 9 s, a 60 mm speed bump at 13 s, a 15 mm bump on the right 1.6 s before the end; the rear posts one
     wheelbase later), 0.5-30 Hz: the defaults (first drive with a partly free end, 3 passes), the end held
     (0 passes) and free (10 passes); 8 runs each
  G  the same target, band 0.1-30 Hz; 8 runs

Drive errors are printed twice: with 1 s left out at each end (the report's figure) and over the whole window,
ends included, with the last second on its own (the record's end is the weakly determined part).

Wall times are measured per phase (target run, identification, each iteration) after a warm-up run that loads
(or, on a cold numba cache, compiles) the engine's kernels -- its time is printed too. No bags are written here:
the CLI writes one per run, their cost is printed at the end. ``python bench/bench_twr.py [--quick]``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rig_sim.control import identify, iterate, target
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig.description import load_test


def perturbed(v):
    """+10 % body mass (total mass raised by 10 % of the sprung mass) and pitch/roll inertia, -20 % dampers."""
    return v.replace(mass=v.mass + 0.1 * v.body_mass, inertia_pitch=1.1 * v.inertia_pitch,
                     inertia_roll=1.1 * v.inertia_roll, front=v.front.replace(ms=1.1 * v.front.ms, cs=0.8 * v.front.cs),
                     rear=v.rear.replace(ms=1.1 * v.rear.ms, cs=0.8 * v.rear.cs))


def table(name: str, res: iterate.TWRResult, times: list[float]) -> None:
    """Print the per-iteration and per-channel figures of one case."""
    print(f"\n== {name}: band {res.config.band[0]:g}-{res.config.band[1]:g} Hz")
    print(f"{'run':>4} {'worst in-band %':>16} {'worst full %':>13} {'min TRAC':>9} {'min TRAC in-band':>17} "
          f"{'max drive err %':>16} {'wall s':>7}")
    for it, dt in zip(res.iterations, times):
        de = "-" if it.drive_error is None else f"{100 * float(np.max(it.drive_error)):.2f}"
        print(f"{it.index:>4} {100 * it.worst_in_band:16.3f} {100 * it.worst_full_band:13.2f} {it.min_trac:9.5f} "
              f"{min(m.trac_in_band for m in it.metrics):17.6f} {de:>16} {dt:7.2f}")
    last = res.iterations[-1]
    print(f"{'channel':>14} {'in-band % per run':>40}  {'full %':>7} {'floor %':>8} {'TRAC':>8}")
    for i, c in enumerate(res.target.channels):
        m = last.metrics[i]
        runs = " ".join(f"{100 * it.metrics[i].in_band:.3f}" for it in res.iterations)
        print(f"{c:>14} {runs:>40}  {100 * m.full_band:7.2f} {100 * m.floor:8.2f} {m.trac:8.5f}")
    if last.drive_error is not None:
        print("drive error (0.5-20 Hz, 1 s edges out) per post, last run: "
              + ", ".join(f"{p} {100 * e:.2f} %" for p, e in zip(("FL", "FR", "RL", "RR"), last.drive_error)))
        print("drive error over the whole window per run (ends included) | its last second:")
        for it in res.iterations:
            print(f"  run {it.index}: " + " ".join(f"{100 * e:5.2f}" for e in it.drive_error_window) + " | "
                  + " ".join(f"{100 * e:5.1f}" for e in it.drive_error_last_s))
    for it in res.iterations:
        if it.limit is not None:
            print(f"  run {it.index}: {it.limit.message}")


def events_target(v, duration: float = 20.0, speed: float = 10.0, seed: int = 7, last_bump: float | None = None):
    """Case F's target: an ISO class D road at ``speed`` [m/s] with four discrete events (module doc; the last one
    at ``last_bump`` [s], default 1.6 s before the end), run as a drive file on the default rig; returns the target
    (true drive = its command)."""
    from rig_sim.control.drive import run_drive
    from rig_sim.rig.description import TestSpec
    from rig_sim.rig.profiles import command_track

    spec = TestSpec(profile="iso_shaping", road_class="D", speed=speed, duration=duration, seed=seed)
    u = command_track(spec, v).displacement.copy()
    t = np.arange(u.shape[1]) * spec.sample_period
    lag = v.wheelbase / speed

    def bump(t0: float, height: float, length: float, posts) -> None:  # half-cosine, height [m], length [m]
        for p in posts:
            tt = t - t0 - (lag if p >= 2 else 0.0)
            m = (tt >= 0.0) & (tt <= length / speed)
            u[p, m] += 0.5 * height * (1.0 - np.cos(2.0 * np.pi * tt[m] * speed / length))

    bump(4.0, 0.015, 1.0, (0, 1, 2, 3))
    bump(9.0, -0.020, 0.8, (0, 2))
    bump(13.0, 0.060, 4.0, (0, 1, 2, 3))
    bump(duration - 1.6 if last_bump is None else last_bump, 0.015, 1.0, (1, 3))
    _, run = run_drive(u, TestSpec(sample_period=spec.sample_period), v,
                       Path(tempfile.mkdtemp(prefix="bench_twr_f_")) / "true.csv", test_id="class_d_events")
    return target.from_run(run)


def first_run(res: iterate.TWRResult, tol: float) -> int | None:
    """Index of the first run whose worst in-band error <= tol."""
    return next((it.index for it in res.iterations if it.worst_in_band <= tol), None)


def run_case(tg, vehicle, frf, cfg, work) -> tuple[iterate.TWRResult, list[float]]:
    times: list[float] = []
    t = [time.perf_counter()]

    def tick(_it, _res) -> None:
        now = time.perf_counter()
        times.append(now - t[0])
        t[0] = now

    return iterate.replicate(tg, vehicle, frf, cfg, work_dir=work, on_iteration=tick), times


def main() -> None:
    quick = "--quick" in sys.argv
    v = load_vehicle()
    work = Path(tempfile.mkdtemp(prefix="bench_twr_"))
    spec = load_test(config_dir() / "tests" / "iso_road.yaml")
    t0 = time.perf_counter()
    run_test(spec.replace(duration=0.6), v)  # the engine's compiled kernels load (or compile, on a cold cache)
    print(f"engine warm-up (0.6 s test; includes any JIT compilation): {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    tg = target.from_run(run_test(spec, v))
    t_target = time.perf_counter() - t0
    t0 = time.perf_counter()
    frf, _, note = identify.identify(v, iterate.base_spec(tg), tg.channels, identify.IdentifyConfig(), work / "a")
    t_id = time.perf_counter() - t0
    print(f"target run {t_target:.2f} s ({tg.n} samples); identification {t_id:.2f} s "
          f"({frf.info['segments']} Welch averages of {frf.info['nperseg']} samples, df {frf.f[1]:.4f} Hz)"
          + (f"; {note.message}" if note else ""))
    m = (frf.f >= 0.5) & (frf.f <= 30.0)
    print(f"FRF 0.5-30 Hz: multiple coherence min {np.min(frf.coherence[m]):.4f}, condition number "
          f"median {np.median(frf.cond[m]):.1f} max {np.max(frf.cond[m]):.1f}")

    res_a, times_a = run_case(tg, v, frf, iterate.TWRConfig(max_iterations=8), work / "a")
    table("A: FRF of the same vehicle", res_a, times_a)
    k1, k05 = first_run(res_a, 0.01), first_run(res_a, 0.005)
    runs1 = None if k1 is None else k1 + 1
    runs05 = None if k05 is None else k05 + 1
    print(f"A: <= 1 % in-band on every channel after {runs1} runs, <= 0.5 % after {runs05} runs")
    if k05 is not None:
        demo = t_target + t_id + sum(times_a[:k05 + 1])
        print(f"A: demo wall time to <= 0.5 % (target + identification + {k05 + 1} runs): {demo:.2f} s")
    print(f"A: wall time of all 8 runs + target + identification: {t_target + t_id + sum(times_a):.2f} s")
    print(f"load average: {__import__('os').getloadavg()}")
    if quick:
        return

    t0 = time.perf_counter()
    frf_b, _, _ = identify.identify(perturbed(v), iterate.base_spec(tg), tg.channels, identify.IdentifyConfig(),
                                    work / "b")
    t_idb = time.perf_counter() - t0
    res_b, times_b = run_case(tg, v, frf_b, iterate.TWRConfig(max_iterations=6), work / "b")
    table("B: FRF of the +10 % mass/inertia, -20 % damper vehicle", res_b, times_b)
    kb = first_run(res_b, 0.01)
    print(f"B: identification {t_idb:.2f} s; <= 1 % in-band on every channel after "
          f"{None if kb is None else kb + 1} runs")

    res_c, times_c = run_case(tg, v, frf, iterate.TWRConfig(band=(0.1, 30.0), max_iterations=8), work / "c")
    table("C (stretch): band 0.1-30 Hz, FRF of A", res_c, times_c)
    best = min(res_c.iterations, key=lambda it: it.worst_full_band)
    print(f"C: best worst-channel full-band error {100 * best.worst_full_band:.2f} % (run {best.index}); "
          f"A's best {100 * min(it.worst_full_band for it in res_a.iterations):.2f} %")
    res_d, times_d = run_case(tg, v, frf, iterate.TWRConfig(band=(0.1, 60.0), edge=0.5, max_iterations=8),
                              work / "d")
    table("D (stretch): band 0.1-60 Hz, half-octave edges, FRF of A", res_d, times_d)
    best = min(res_d.iterations, key=lambda it: it.worst_full_band)
    print(f"D: best worst-channel full-band error {100 * best.worst_full_band:.2f} % (run {best.index})")
    res_e, times_e = run_case(tg, v, frf, iterate.TWRConfig(band=(0.1, 60.0), edge=1.0, max_iterations=2),
                              work / "e")
    table("E: band 0.1-60 Hz, one-octave edges (acceleration limit)", res_e, times_e)

    tg_f = events_target(v)
    for name, cfg in (("F: class D + events, 0.5-30 Hz (defaults: free end 3 passes)",
                       iterate.TWRConfig(max_iterations=8)),
                      ("F: class D + events, 0.5-30 Hz, end held (free_end_passes 0)",
                       iterate.TWRConfig(max_iterations=8, free_end_passes=0)),
                      ("F: class D + events, 0.5-30 Hz, end free (10 passes)",
                       iterate.TWRConfig(max_iterations=8, free_end_passes=10)),
                      ("G: class D + events, 0.1-30 Hz", iterate.TWRConfig(band=(0.1, 30.0), max_iterations=8))):
        res_f, times_f = run_case(tg_f, v, frf, cfg, work / "f")
        table(name, res_f, times_f)
        k1 = first_run(res_f, 0.01)
        print(f"{name[:1]}: <= 1 % in-band after {None if k1 is None else k1 + 1} runs; scaled runs: "
              f"{sum(it.limit is not None for it in res_f.iterations)}")

    from rig_sim.recording import write_run_bag

    _, r = __import__("rig_sim.control.drive", fromlist=["run_drive"]).run_drive(
        res_a.best.drive, iterate.base_spec(tg), v, work / "bag_drive.csv")
    t0 = time.perf_counter()
    write_run_bag(r, work / "bag", overwrite=True)
    print(f"\nbag of one run (CLI, per iteration): {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
