"""Benchmark of the physics hot path the live nodes run: prints us/sample figures (not a test).

    cd /work/main && source tools/env.sh && python bench/bench_engine.py [--samples 2000] [--repeat 5]

Figures: Simulator.step_block (full_vehicle, corner) and ActuatorBank.step_block at block sizes 1/50/1000,
FullVehicle.derivatives and FullVehicle.outputs per call (and outputs vectorised over a 50-sample block when
the model supports (14, n) states), run_test end to end. Each figure is the best (min) and the median of
``--repeat`` runs, in microseconds per sample (per call for the single-call rows). The machine is shared, so
compare min figures; the median shows the noise.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rig_sim.engine import Simulator, run_test
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.params import load_vehicle
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track

VEHICLE = load_vehicle()
BLOCKS = (1, 50, 1000)


def _timeit(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def _row(name: str, best: float, med: float, per: int, unit: str = "us/sample") -> None:
    print(f"{name:<44s} {best / per * 1e6:10.2f} {med / per * 1e6:10.2f}  {unit}")


def _road(n: int):
    tr = command_track(TestSpec(profile="iso_psd", duration=(n - 1) * 0.001, start_delay=0.0, seed=0,
                                parameters_yaml="taper: 0.2"), VEHICLE)
    return tr.t, tr.displacement


def bench_simulator(model: str, n: int, repeat: int) -> None:
    t, zr = _road(n)
    sim = Simulator(VEHICLE, model=model, dt=0.001)
    for b in BLOCKS:
        m = n if b > 1 else min(n, 500)

        def run(b=b, m=m):
            sim.reset()
            for i in range(0, m, b):
                sim.step_block(t[i:i + b], zr[:, i:i + b])

        best, med = _timeit(run, repeat)
        _row(f"Simulator {model} block {b}", best, med, m)


def bench_full_vehicle(repeat: int) -> None:
    fv = FullVehicle(VEHICLE)
    rng = np.random.default_rng(0)
    x = rng.normal(size=14) * 0.01
    u = rng.normal(size=4) * 0.01
    calls = 2000
    best, med = _timeit(lambda: [fv.derivatives(x, u) for _ in range(calls)], repeat)
    _row("FullVehicle.derivatives (1 call)", best, med, calls, "us/call")
    calls = 500
    best, med = _timeit(lambda: [fv.outputs(x, u) for _ in range(calls)], repeat)
    _row("FullVehicle.outputs (1 sample)", best, med, calls, "us/call")
    X = rng.normal(size=(14, 50)) * 0.01
    U = rng.normal(size=(4, 50)) * 0.01
    try:
        fv.outputs(X, U)
    except Exception:
        print(f"{'FullVehicle.outputs (14, 50) block':<44s} {'n/a':>10s}")
        return
    best, med = _timeit(lambda: [fv.outputs(X, U) for _ in range(40)], repeat)
    _row("FullVehicle.outputs (14, 50) block", best, med, 40 * 50)


def bench_actuator(n: int, repeat: int) -> None:
    _, zr = _road(n)
    bank = ActuatorBank(ActuatorLimits(), ServoParams())
    for b in BLOCKS:
        m = n if b > 1 else min(n, 1000)

        def run(b=b, m=m):
            bank.reset()
            for i in range(0, m, b):
                bank.step_block(zr[:, i:i + b])

        best, med = _timeit(run, repeat)
        _row(f"ActuatorBank block {b}", best, med, m)


def bench_run_test(repeat: int) -> None:
    for model in ("full_vehicle", "corner"):
        spec = TestSpec(profile="iso_psd", duration=2.0, seed=1, model=model)
        for b in (50, 1000):
            best, med = _timeit(lambda spec=spec, b=b: run_test(spec, VEHICLE, block_size=b), max(2, repeat // 2))
            _row(f"run_test {model} block {b}", best, med, spec.n_samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"{'':<44s} {'min':>10s} {'median':>10s}")
    bench_simulator("full_vehicle", args.samples, args.repeat)
    bench_simulator("corner", args.samples, args.repeat)
    bench_full_vehicle(args.repeat)
    bench_actuator(args.samples, args.repeat)
    bench_run_test(args.repeat)


if __name__ == "__main__":
    main()
