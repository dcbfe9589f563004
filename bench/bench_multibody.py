"""Speed of the MuJoCo twins (docs/validation.md, docs/performance.md): prints the figures, asserts nothing.

  1  the paper's corner in MuJoCo (2 DOF, RK4 at 1 kHz) on a 30 s ISO class C road, one run
  2  the Macpherson twin (5 joints + the ball-joint constraint, RK4 at 1 kHz), the same road, one run
  3  a batch of 32 Macpherson twins of the Table 3 design (mujoco.rollout, 1 and 2 threads), 10 s each

Real-time factor = simulated seconds / wall seconds (best of --repeat). The machine is shared: the load
average (``uptime``) is printed before and after. ``python bench/bench_multibody.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from rig_sim.model.params import load_vehicle
from rig_sim.multibody.compare import drive, road_spec
from rig_sim.multibody.hardpoints import load_multibody
from rig_sim.multibody.macpherson import macpherson
from rig_sim.multibody.paper_corner import paper_corner
from rig_sim.multibody.simulate import simulate


def load() -> str:
    """The 1/5/15-minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def best(fn, repeat: int) -> float:
    """Best wall time [s] of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"load average before: {load()}")
    veh = load_vehicle()
    mb = load_multibody(vehicle=veh)
    dr = drive(road_spec("C", 30.0), veh)
    sim_s = dr.zr.size * dr.dt
    for name, tw in (("paper corner (MuJoCo)", paper_corner(veh.front, dr.dt)),
                     ("Macpherson twin", macpherson(mb, veh.front, veh.kinematics, dt=dr.dt))):
        wall = best(lambda tw=tw: simulate([tw], dr.zr, dr.dt), args.repeat)
        print(f"{name:24s} 30 s road: {wall:.3f} s wall, {sim_s / wall:.0f}x real time")
    rng = np.random.default_rng(1)
    designs = [veh.front.replace(C=float(c), B=float(b)) for c, b in zip(rng.uniform(0.3, 0.4, 32),
                                                                        rng.uniform(0.27, 0.37, 32), strict=True)]
    t0 = time.perf_counter()
    twins = [macpherson(mb, p, veh.kinematics, dt=dr.dt, rederive=True, check=False) for p in designs]
    build = time.perf_counter() - t0
    zr = dr.zr[:10001]
    for threads in (1, 2):
        wall = best(lambda threads=threads: simulate(twins, zr, dr.dt, threads=threads), args.repeat)
        print(f"batch of 32 twins x 10 s, {threads} thread(s): {wall:.2f} s wall, {32 * 10.0 / wall:.0f}x real time "
              f"(sum over twins); building the 32 models {build:.2f} s")
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
