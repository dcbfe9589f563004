"""Why kernel.corner_group keeps its scratch arrays in its stack frame (numba codegen, ``kernel._stack``): the
same loop with heap scratch (``np.empty``), built from kernel.py's own source at run time, timed interleaved on
the same inputs (not a test; the machine is shared, so CPU time of this process, best and median of repeats).

    cd /work/main && source tools/env.sh && python bench/bench_kernel_scratch.py [--duration 5] [--sets 256]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig_sim.engine import kernel  # noqa: E402
from rig_sim.engine.run import _corner_vectors, _posts  # noqa: E402
from rig_sim.model import corner_eqs as ceq  # noqa: E402
from rig_sim.model.params import load_vehicle  # noqa: E402
from rig_sim.rig.description import TestSpec  # noqa: E402


def heap_kernel(tmp: Path):
    """kernel.py with every ``_stack(...)`` / ``_stack3(...)`` of corner_group replaced by ``np.empty((...))``."""
    src = (ROOT / "rig_sim" / "engine" / "kernel.py").read_text()
    i = src.index("def corner_group(")
    body = re.sub(r"_stack3?\(([^()]*)\)", r"np.empty((\1))", src[i:])
    body = body.replace("drop_if_stale(globals(), __name__, [_corner_eqs.__file__, _vehicle_eqs.__file__])", "")
    path = tmp / "kernel_heap.py"
    path.write_text(src[:i] + body)
    spec = importlib.util.spec_from_file_location("kernel_heap", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="test length [s]")
    ap.add_argument("--sets", type=int, default=256, help="parameter sets")
    ap.add_argument("--repeat", type=int, default=9, help="interleaved repeats")
    args = ap.parse_args()
    v = load_vehicle()
    spec = TestSpec(profile="iso_shaping", road_class="C", speed=20.0, duration=args.duration, start_delay=0.0,
                    model="corner").validate()
    rng = np.random.default_rng(1)
    items = [v.front.replace(ks=float(v.front.ks * rng.uniform(0.7, 1.3)), cs=float(v.front.cs * rng.uniform(0.7, 1.3)))
             for _ in range(args.sets)]
    D = _corner_vectors(items, v)
    t, post, _ = _posts(spec, v)
    U = np.ascontiguousarray(post)
    n, N = t.size, args.sets
    sel = np.array([ceq.OUTPUTS.index("zs_ddot"), ceq.OUTPUTS.index("d")], dtype=np.int64)

    def run(mod) -> tuple[float, np.ndarray]:
        Y = np.empty((N, 2, n))
        fk, fx = np.full(N, -1, np.int64), np.zeros((N, 4))
        t0 = time.process_time()
        mod.corner_sets(D, U, spec.sample_period, 1e3, sel, False, Y, np.empty((1, 4, 1)), False, 0, N, fk, fx)
        return time.process_time() - t0, Y

    with tempfile.TemporaryDirectory() as tmp:
        heap = heap_kernel(Path(tmp))
        sides = {"stack (package)": kernel, "heap (np.empty)": heap}
        ref = {k: run(m)[1] for k, m in sides.items()}  # compile + first touch
        same = np.array_equal(*ref.values())
        times: dict[str, list[float]] = {k: [] for k in sides}
        for i in range(args.repeat):
            for k in (list(sides) if i % 2 == 0 else list(sides)[::-1]):
                times[k].append(run(sides[k])[0])
    print(os.popen("uptime").read().strip())
    print(f"corner_sets, {N} sets x {n} samples; results equal bit for bit: {same}")
    for k, ts in times.items():
        ts.sort()
        print(f"  {k:16s} best {N * n / ts[0]:.3e}  median {N * n / ts[len(ts) // 2]:.3e} sample-steps per CPU s")


if __name__ == "__main__":
    main()
