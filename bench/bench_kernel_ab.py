"""A/B timing of the compiled kernels: the package's ``rig_sim.engine.kernel`` against another version of the
three kernel files (``rig_sim/model/corner_eqs.py``, ``rig_sim/model/vehicle_eqs.py``, ``rig_sim/engine/kernel.py``)
taken from a git revision or a folder (a scratch prototype), both compiled in this process and timed interleaved
on the same inputs (not a test; the machine is shared, so CPU time of this process, best and median of repeats,
and the load average).

    cd /work/main && source tools/env.sh && python bench/bench_kernel_ab.py --against HEAD~1 [--model corner]
        [--sets 256] [--duration 5] [--repeat 9]

The corner is timed through ``corner_sets`` (the 8-lane batch loop ``run_batch`` uses; ``--loop simulate``: the
one-set loop of the live Simulator and ``run_test``), the full vehicle through ``simulate_sets``. A folder may hold
only some of the three files (the others are the package's); a B kernel that defines ``bench_params(D)`` gets its
parameter table converted by it (a prototype with another layout).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig_sim.engine import kernel  # noqa: E402
from rig_sim.engine.run import _corner_vectors, _posts, _vehicle_batch  # noqa: E402
from rig_sim.model import corner_eqs as ceq  # noqa: E402
from rig_sim.model.params import load_vehicle  # noqa: E402
from rig_sim.rig.description import TestSpec  # noqa: E402

FILES = {"ab_corner_eqs": "rig_sim/model/corner_eqs.py", "ab_vehicle_eqs": "rig_sim/model/vehicle_eqs.py",
         "ab_kernel": "rig_sim/engine/kernel.py"}


def _source(against: str, rel: str) -> str:
    folder = Path(against)
    if folder.is_dir():
        f = folder / Path(rel).name
        return (f if f.exists() else ROOT / rel).read_text()
    return subprocess.run(["git", "-C", str(ROOT), "show", f"{against}:{rel}"], check=True, capture_output=True,
                          text=True).stdout


def load_b(against: str, tmp: Path):
    """The B side's kernel module: the three files under new names, importing each other, without the package's
    cache-staleness hook (their cache lives in ``tmp``)."""
    for name, rel in FILES.items():
        src = _source(against, rel)
        src = src.replace("from rig_sim.model.corner_eqs import", "from ab_corner_eqs import")
        src = src.replace("from rig_sim.model.vehicle_eqs import", "from ab_vehicle_eqs import")
        src = src[:src.index("from rig_sim.model import corner_eqs as _corner_eqs")] if "drop_if_stale(" in src \
            else src
        (tmp / f"{name}.py").write_text(src)
    sys.path.insert(0, str(tmp))
    spec = importlib.util.spec_from_file_location("ab_kernel", tmp / "ab_kernel.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ab_kernel"] = mod
    spec.loader.exec_module(mod)
    return mod


def inputs(model: str, sets: int, duration: float):
    """(D, U, dt, sel) of ``sets`` parameter sets driven by a class C ISO road of ``duration`` s."""
    v = load_vehicle()
    spec = TestSpec(profile="iso_shaping", road_class="C", speed=20.0, duration=duration, start_delay=0.0,
                    model=model).validate()
    rng = np.random.default_rng(1)
    if model == "corner":
        items = [v.front.replace(ks=float(v.front.ks * rng.uniform(0.7, 1.3)),
                                 cs=float(v.front.cs * rng.uniform(0.7, 1.3))) for _ in range(sets)]
        D = _corner_vectors(items, v)
        _t, post, _ = _posts(spec, v)
        names = ceq.OUTPUTS
        sel = [names.index("zs_ddot"), names.index("d")]
    else:
        items = [v.replace(mass=float(v.mass * rng.uniform(0.9, 1.1)),
                           front=v.front.replace(ks=float(v.front.ks * rng.uniform(0.8, 1.2)))) for _ in range(sets)]
        D, names, _g, posts, _t, _f = _vehicle_batch(spec, items)
        post = posts[0]
        sel = [0, len(names) - 1]
    return D, np.ascontiguousarray(post), spec.sample_period, np.array(sel, dtype=np.int64)


def runner(model: str, D: np.ndarray, U: np.ndarray, dt: float, sel: np.ndarray, loop: str = "batch"):
    """fn(kernel module) -> (CPU s, outputs) of one run of every set."""
    N, n = D.shape[0], U.shape[1]
    ns = 4 if model == "corner" else 14

    def run(mod) -> tuple[float, np.ndarray]:
        Dm = mod.bench_params(D) if hasattr(mod, "bench_params") else D
        Y = np.empty((N, sel.size, n))
        fk, fx = np.full(N, -1, np.int64), np.zeros((N, ns))
        S = np.empty((1, ns, 1))
        t0 = time.process_time()
        if model == "corner" and loop == "batch":
            mod.corner_sets(Dm, U, dt, 1e3, sel, False, Y, S, False, 0, N, fk, fx)
        else:
            tag = mod.MODEL_CORNER if model == "corner" else mod.MODEL_VEHICLE
            mod.simulate_sets(tag, Dm, U, dt, 1, 1e3, sel, False, Y, S, False, 0, N, fk, fx)
        return time.process_time() - t0, Y

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, help="git revision or folder of the B side's kernel files")
    ap.add_argument("--model", choices=("corner", "full_vehicle"), default="corner")
    ap.add_argument("--loop", choices=("batch", "simulate"), default="batch", help="the corner's loop")
    ap.add_argument("--duration", type=float, default=5.0, help="test length [s]")
    ap.add_argument("--sets", type=int, default=256, help="parameter sets")
    ap.add_argument("--repeat", type=int, default=9, help="interleaved repeats")
    args = ap.parse_args()
    D, U, dt, sel = inputs(args.model, args.sets, args.duration)
    run = runner(args.model, D, U, dt, sel, args.loop)
    with tempfile.TemporaryDirectory() as tmp:
        sides = {"A package": kernel, f"B {args.against}": load_b(args.against, Path(tmp))}
        ref = {k: run(m)[1] for k, m in sides.items()}  # compile + first touch
        same = np.array_equal(*ref.values())
        times: dict[str, list[float]] = {k: [] for k in sides}
        for i in range(args.repeat):
            for k in (list(sides) if i % 2 == 0 else list(sides)[::-1]):
                times[k].append(run(sides[k])[0])
    samples = args.sets * U.shape[1]
    print(os.popen("uptime").read().strip())
    loop = "simulate" if args.model != "corner" else args.loop
    print(f"{args.model} ({loop}): {args.sets} sets x {U.shape[1]} samples, {args.repeat} interleaved repeats; "
          f"results equal bit for bit: {same}")
    for k, ts in times.items():
        ts.sort()
        print(f"  {k:24s} best {samples / ts[0]:.3e}  median {samples / ts[len(ts) // 2]:.3e} sample-steps per CPU s")


if __name__ == "__main__":
    main()
