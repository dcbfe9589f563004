"""Compile every kernel once into numba's on-disk cache, so that nodes, tests and ``make run`` start warm.

    python -m rig_sim.engine.warm            # load or compile all kernels, print the time
    python -m rig_sim.engine.warm --cold     # compile from nothing into a throw-away cache (measures a cold start)

tools/setup.sh runs the first form (a stamped step: again only when a kernel source or the numba pin changes).
The cache lives next to the sources (``rig_sim/*/__pycache__``, numba's default), shared by the source tree and
the colcon symlink install.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time


def warm() -> tuple[float, float]:
    """Run every compiled entry point once on a tiny input (corner and full vehicle: model wrappers, live
    Simulator, batch); returns (wall, CPU) time [s] (imports included)."""
    t0, c0 = time.perf_counter(), time.process_time()
    import numpy as np

    from rig_sim.engine import Simulator, run_batch
    from rig_sim.model.corner import MacphersonCorner
    from rig_sim.model.full_vehicle import FullVehicle
    from rig_sim.model.params import CornerParams, load_vehicle
    from rig_sim.rig.description import TestSpec

    v = load_vehicle()
    c = MacphersonCorner(v.front, v.kinematics)
    c.outputs(np.zeros(4), 0.0)
    c.kinematics.angles(0.01)
    c.energy(np.zeros(4))
    c.strut_length(0.0)
    MacphersonCorner(CornerParams.stack([v.front, v.front]), v.kinematics).derivatives(np.zeros((4, 2)), 0.0)
    FullVehicle(v).outputs(np.zeros(14), np.zeros(4))
    t = np.arange(3) * 0.001
    for model in ("corner", "full_vehicle"):
        Simulator(v, model=model).step_block(t, np.zeros((4, 3)))
    spec = TestSpec(profile="sine", duration=0.01, start_delay=0.0)
    run_batch(spec, [v.front], v, channels=("zs_ddot",))
    run_batch(spec, None, vehicles=[v], channels=("acc_cg",))
    return time.perf_counter() - t0, time.process_time() - c0


def cold() -> tuple[float, float]:
    """(wall, CPU) time [s] of :func:`warm` in a fresh process with an empty numba cache (every kernel
    compiled; the process start and imports included)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
        out = subprocess.run([sys.executable, "-m", "rig_sim.engine.warm", "--quiet"], env=env, check=True,
                             capture_output=True, text=True)
    wall, cpu = (float(v) for v in out.stdout.split())
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rig_sim.engine.warm", description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="compile from nothing into a throw-away cache")
    ap.add_argument("--quiet", action="store_true", help="print only the seconds")
    a = ap.parse_args(argv)
    wall, cpu = cold() if a.cold else warm()
    print(f"{wall:.3f} {cpu:.3f}" if a.quiet else
          f"[warm] kernels {'compiled cold' if a.cold else 'ready'} in {wall:.1f} s ({cpu:.1f} s CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
