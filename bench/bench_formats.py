"""Measured data in and out (docs/measured_data.md): prints the figures, asserts nothing.

  road    command_track of a measured OpenCRG road (ISO class C, 1.3 km at 10 mm, read included), 60 s at 1 kHz and
          20 m/s: the anti-alias filter is on (the rig's samples are 20 mm apart on the road)
  files   write + read of 92 channels x 60 001 samples (a 60 s bag's channels) as RPC III, MDF4 and CSV
  export  ``analysis export`` of a 60 s corner-model batch bag to each format (bag read included)

Best of ``--repeat`` runs (default 3) after one warm-up; the load average is printed with the figures, the machine
is shared. ``python bench/bench_formats.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pyopencrg

from rig_sim import formats
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.recording import write_run_bag
from rig_sim.rig import road
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track


def best_of(fn, repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def crg_road(path: Path, vehicle) -> Path:
    dx = 0.01
    x = np.arange(round(1300.0 / dx) + 1) * dx
    z, _, _ = road.psd_road(x, "C", 1.0, 0.0, 0.5, np.random.default_rng(1))
    tf, tr = vehicle.track_front / 2, vehicle.track_rear / 2
    grid = np.column_stack([z[1], z[1], z[1], z[0], z[0], z[0]])
    pyopencrg.CrgRoad(grid, u_inc=dx, v=np.array([-1.0, -tf, -tr, tr, tf, 1.0])).save(str(path), fmt="KRBI")
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    vehicle = load_vehicle()
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores)")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        spec = TestSpec(profile="measured", drive_file=str(crg_road(d / "c.crg", vehicle)), speed=20.0,
                        duration=60.0)
        t = best_of(lambda: command_track(spec, vehicle), args.repeat)
        print(f"road:   measured CRG road, 60 s at 1 kHz, 20 m/s: {t:.3f} s")
        run = run_test(spec.replace(model="corner", duration=60.0), vehicle)
        bag = write_run_bag(run, d / "bag", start_ns=1_766_300_000_000_000_000)
        from analysis.export import bag_channels, export

        cs = bag_channels(bag, log=lambda _m: None)
        for ext in (".rsp", ".mf4", ".csv"):
            path = d / f"x{ext}"
            tw = best_of(lambda path=path: formats.write_channels(path, cs), args.repeat)
            tr = best_of(lambda path=path: formats.read_channels(path), args.repeat)
            mb = path.stat().st_size / 1e6
            print(f"files:  {ext:5} {len(cs.names)} ch x {cs.n} samples: write {tw:.3f} s, read {tr:.3f} s, "
                  f"{mb:.1f} MB")
        for fmt in ("rsp", "mf4", "csv"):
            te = best_of(lambda fmt=fmt: export(bag, fmt, d / f"e.{fmt}", log=lambda _m: None), args.repeat)
            print(f"export: {fmt:5} 60 s bag: {te:.3f} s")
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
