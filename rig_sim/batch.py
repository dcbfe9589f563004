"""Batch: run a described test through the physics core and write the bag a live recording would hold.

Same topics, types, QoS metadata, stamps and contents as ``recorder`` writes from a live ``rig`` +
``suspension`` session of the same test and block size -- faster than real time and without DDS.
The message contents come from the same core chain the nodes run (``rig_sim.engine.run.run_test``)
and the same dict builders (``rig_sim.streams``); only the receive times (MCAP log times) differ:
here a block is "received" at the stamp of its last sample.

    batch --test config/tests/step.yaml -o bags/step_batch [--set amplitude=0.02] [--block-size 50]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from rig_sim import streams, topics
from rig_sim.bag import qos as bag_qos
from rig_sim.bag import serde
from rig_sim.bag.writer import BagWriter
from rig_sim.engine.run import RunResult, run_test
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig.description import apply_overrides, load_test

#: RigStatus states, as in RigStatus.msg
_STATES = {"settling": 1, "running": 2, "finished": 3, "fault": 4}


def _block(d: Mapping[str, Any], sl: slice) -> dict[str, Any]:
    return {k: (v[sl] if hasattr(v, "shape") else _block(v, sl) if isinstance(v, Mapping) else v) for k, v in d.items()}


def status_dict(state: str, reason: str, test_id: str, ns: int, samples: int, sample_period: float,
                post: str = "", limit: str = "") -> dict[str, Any]:
    """RigStatus fields (the live rig's progress fields -- duration, percent, margins, consumers -- left at 0)."""
    return {**serde.zero_message("rig_interfaces/msg/RigStatus"),
            "header": streams.header_dict(ns, "rig"), "state": _STATES[state], "state_name": state, "reason": reason,
            "test_id": test_id, "fault_post": post, "fault_limit": limit, "elapsed": samples * sample_period,
            "samples": samples}


def write_run_bag(result: RunResult, path: str | Path, start_ns: int = 0, block_size: int = 50,
                  include: Iterable[str] | None = None, metadata: Mapping[str, Mapping[str, str]] | None = None,
                  overwrite: bool = False, compression: str = "zstd") -> Path:
    """Write ``result`` as a rosbag2 MCAP bag at ``path``; return the path.

    start_ns: stamp of sample 0 [ns] (the live rig's ``start_stamp``); block_size: samples per message;
    include: topics to write (default: every recorded topic); metadata: extra MCAP metadata records
    (name -> str map), e.g. a campaign's sample parameters.
    """
    spec = result.spec
    wanted = set(include) if include is not None else set(topics.RECORDED)
    period_ns = streams.period_ns(spec.sample_period)
    with BagWriter(path, overwrite=overwrite, compression=compression) as bag:
        for name, (msgtype, q) in topics.RECORDED.items():
            if name in wanted:
                bag.add_topic(name, msgtype, [bag_qos.offered(q)])
        desc = {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns)}
        bag.write_metadata("rig_sim.test", streams.metadata_record(desc))
        for name, record in (metadata or {}).items():
            bag.write_metadata(name, streams.metadata_record(record))
        if topics.TEST in wanted:
            bag.write_message(topics.TEST, desc, start_ns)
        if topics.STATUS in wanted:
            first = "settling" if spec.start_delay > 0 else "running"
            bag.write_message(topics.STATUS, status_dict(first, f"test {spec.test_id} started: {spec.profile}, "
                                                         f"{spec.duration} s", spec.test_id, start_ns, 0,
                                                         spec.sample_period), start_ns)
        running_sent = spec.start_delay <= 0
        n = result.n
        for i0 in range(0, n, block_size):
            i1 = min(i0 + block_size, n)
            sl = slice(i0, i1)
            log_ns = start_ns + (i1 - 1) * period_ns
            if topics.ACTUATOR in wanted:
                blk = _ActuatorView(result, sl, i0, spec.sample_period)
                bag.write_message(topics.ACTUATOR, streams.actuator_state_dict(blk, start_ns), log_ns)
            if topics.CLOCK in wanted:
                bag.write_message(topics.CLOCK, {"clock": streams.time_dict(log_ns)}, log_ns)
            if topics.SENSORS in wanted:
                bag.write_message(topics.SENSORS, streams.sensor_frame_dict(
                    start_ns, i0, spec.sample_period, _block(result.sensors, sl)), log_ns)
            if topics.STATE in wanted:
                bag.write_message(topics.STATE, streams.suspension_state_dict(
                    start_ns, i0, spec.sample_period, _block(result.suspension, sl)), log_ns)
            if topics.STATUS in wanted and not running_sent and i1 * spec.sample_period >= spec.start_delay:
                bag.write_message(topics.STATUS, status_dict("running", f"test {spec.test_id} running", spec.test_id,
                                                             log_ns, i1, spec.sample_period), log_ns)
                running_sent = True
        if topics.STATUS in wanted:
            end_ns = start_ns + max(n - 1, 0) * period_ns
            if result.fault is not None:
                f = result.fault
                final = status_dict("fault", f"limit breach, test aborted: {f.reason}", spec.test_id, end_ns, n,
                                    spec.sample_period, f.post.lower(), f.limit)
            else:
                final = status_dict("finished", f"test {spec.test_id} completed", spec.test_id, end_ns, n,
                                    spec.sample_period)
            bag.write_message(topics.STATUS, final, end_ns)
    return Path(path)


@dataclasses.dataclass
class _ActuatorView:
    """A slice of ``RunResult.actuator`` shaped like ``ActuatorBlock`` for ``streams.actuator_state_dict``."""

    result: RunResult
    sl: slice
    first_index: int
    sample_period: float

    def __getattr__(self, name: str) -> Any:
        return self.result.actuator[name][:, self.sl]

    @property
    def count(self) -> int:
        return self.sl.stop - self.sl.start


def main(argv: list[str] | None = None) -> int:
    """Command line of ``batch`` (``ros2 run rig_sim batch`` or ``python -m rig_sim.batch``)."""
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
    args = parser.parse_args(argv)
    try:
        if args.block_size < 1:
            raise ParameterError("--block-size", args.block_size, "an integer >= 1 (samples per message)")
        if args.start_stamp is not None and args.start_stamp < 0:
            raise ParameterError("--start-stamp", args.start_stamp, "an integer >= 0 [ns]")
        spec = apply_overrides(load_test(args.test), args.set)
        if not spec.test_id:
            spec = dataclasses.replace(spec, test_id=f"{spec.profile}-batch")
        start_ns = args.start_stamp if args.start_stamp is not None else (time.time_ns() // 1_000_000) * 1_000_000
        t0 = time.perf_counter()
        result = run_test(spec, load_vehicle(args.vehicle))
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
