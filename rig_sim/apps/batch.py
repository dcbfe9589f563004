"""``batch``: run a described test through the physics core and write the bag a live recording would hold.

    batch --test config/tests/step.yaml -o bags/step_batch [--set amplitude=0.02] [--block-size 50]

(``ros2 run rig_sim batch`` on a system install, ``python -m rig_sim.apps.batch`` here.) The bag is written by
:func:`rig_sim.recording.write_run_bag`; afterwards the one-page test summary (``analysis.summary``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from rig_sim import memory
from rig_sim.bag.errors import one_line_warnings
from rig_sim.engine.run import run_test
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.recording import write_run_bag
from rig_sim.rig import preflight
from rig_sim.rig.description import apply_overrides, load_test

#: memory of a run per sample [bytes]: the peak of run_test (tracemalloc, 10 s sine) and the bag's message buffer
BYTES_PER_SAMPLE = {"full_vehicle": 5500, "corner": 3000}


def check_size(spec) -> None:
    """Refuse (ParameterError naming duration) a test whose time histories and bag would not fit in memory."""
    samples = spec.duration / spec.sample_period + 1
    memory.check("duration", spec.duration, samples * BYTES_PER_SAMPLE.get(spec.model, 5500), "a duration",
                 f" for the time histories and bag of {samples:.3g} samples")


def main(argv: list[str] | None = None) -> int:
    """Command line of ``batch``."""
    parser = argparse.ArgumentParser(prog="batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--test", default=str(config_dir() / "tests" / "step.yaml"), help="test YAML file")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a test field")
    parser.add_argument("--vehicle", default=None, help="vehicle YAML (default: the Logan)")
    parser.add_argument("-o", "--output", required=True, help="bag directory to create")
    parser.add_argument("--block-size", type=int, default=50, help="samples per message (as the rig's block_size)")
    parser.add_argument("--start-stamp", type=int, default=None,
                        help="stamp of sample 0 [ns] (default: now, rounded to the ms, like the live rig)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    parser.add_argument("--no-summary", action="store_true",
                        help="skip the one-page test summary (default: written to <output>_summary/summary.html)")
    parser.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)
    args = parser.parse_args(argv)
    one_line_warnings("batch")
    try:
        if args.block_size < 1:
            raise ParameterError("--block-size", args.block_size, "an integer >= 1 (samples per message)")
        if args.start_stamp is not None and args.start_stamp < 0:
            raise ParameterError("--start-stamp", args.start_stamp, "an integer >= 0 [ns]")
        spec = apply_overrides(load_test(args.test), args.set)
        if not spec.test_id:
            spec = dataclasses.replace(spec, test_id=f"{spec.profile}-batch")
        start_ns = args.start_stamp if args.start_stamp is not None else (time.time_ns() // 1_000_000) * 1_000_000
        vehicle = load_vehicle(args.vehicle)
        check_size(spec)  # before the pre-flight's command track and the run allocate anything
        preflight.gate(spec, vehicle, args.run_into_limits, lambda m: print(f"batch: {m}", file=sys.stderr))
        t0 = time.perf_counter()
        result = run_test(spec, vehicle)
        t1 = time.perf_counter()
        path = write_run_bag(result, args.output, start_ns, args.block_size, overwrite=args.overwrite)
        t2 = time.perf_counter()
    except (ParameterError, SimulationError, FileExistsError) as exc:
        print(f"batch: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # output not writable, disk full, ...
        print(f"batch: error: {exc.filename or args.output}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"{path}: {result.n} samples ({result.status}{': ' + result.reason if result.reason else ''}), "
          f"simulated in {t1 - t0:.2f} s ({result.n * spec.sample_period / (t1 - t0):.1f}x real time), "
          f"written in {t2 - t1:.2f} s")
    if not args.no_summary:
        from analysis.summary import run_after_test

        run_after_test(path)
    return 0 if result.status == "finished" else 1



if __name__ == "__main__":
    sys.exit(main())
