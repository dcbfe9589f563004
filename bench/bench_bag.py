"""Bag write/read throughput: our path (100-sample blocks, fast CDR, BagWriter, analysis.reader) beside
rosbags (one message per sample, typestore serialize/deserialize, rosbags' rosbag2 Writer / AnyReader).

A *sample* is all channels of one time step of a stream (one 1 kHz SensorFrame sample = 9 channels;
one SuspensionState sample = 51 channels). Both sides write zstd-compressed MCAP chunks and read back
to per-channel numpy arrays. Message objects / dicts are built before the clock starts on both sides.

Run: ``python bench/bench_bag.py [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from analysis.reader import open_bag
from rig_sim.bag import BagWriter, serde, typesys

STORE = typesys.typestore()
TYPES = {
    "/suspension/sensors": "rig_interfaces/msg/SensorFrame",
    "/suspension/state": "rig_interfaces/msg/SuspensionState",
}
DT = 1e-3


def _blocks(msgtype: str, n_samples: int, block: int) -> list[dict]:
    """Message dicts of ``block`` samples each covering ``n_samples`` samples of random data."""
    rng = np.random.default_rng(0)
    out = []
    for first in range(0, n_samples, block):
        n = min(block, n_samples - first)

        def fill(t: str, n: int = n) -> dict:
            d = serde.zero_message(t)
            for name, desc in STORE.fielddefs[t][1]:
                if desc[0] == 2:
                    d[name] = fill(desc[1], n)
                elif desc[0] == 4:
                    d[name] = rng.normal(size=n)
            return d

        m = fill(msgtype)
        m.update(header=serde.header(round(first * DT * 1e9), "vehicle"), first_index=first, sample_period=DT, count=n)
        out.append(m)
    return out


def _to_rosbags(msgtype: str, msg: dict) -> object:
    kwargs = {}
    for name, desc in STORE.fielddefs[msgtype][1]:
        v = msg[name]
        kwargs[name] = _to_rosbags(desc[1], v) if desc[0] == 2 else v
    return STORE.types[msgtype](**kwargs)


def _timed(fn: Callable[[], object], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_topic(topic: str, msgtype: str, n_samples: int, workdir: Path) -> list[tuple[str, float, float, int]]:
    """Return rows (path, write [samples/s], read [samples/s], bag size [bytes])."""
    rows = []
    for label, block in (("ours, blocks of 100", 100), ("ours, blocks of 1", 1)):
        msgs = _blocks(msgtype, n_samples, block)
        path = workdir / f"ours_{block}"
        logs = [round((m["first_index"] + m["count"]) * DT * 1e9) for m in msgs]

        def write(path: Path = path, msgs: list = msgs, logs: list = logs) -> None:
            shutil.rmtree(path, ignore_errors=True)
            with BagWriter(path) as w:
                w.add_topic(topic, msgtype)
                for m, log in zip(msgs, logs, strict=True):
                    w.write_message(topic, m, log)

        def read(path: Path = path) -> None:
            with open_bag(path) as bag:
                s = bag.read(topic)
            assert len(s) == n_samples

        tw = _timed(write)
        tr = _timed(read)
        size = sum(f.stat().st_size for f in path.iterdir())
        rows.append((label, n_samples / tw, n_samples / tr, size))

    objs = [_to_rosbags(msgtype, m) for m in _blocks(msgtype, n_samples, 1)]
    path = workdir / "rosbags"

    def write_rosbags() -> None:
        shutil.rmtree(path, ignore_errors=True)
        w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w:
            conn = w.add_connection(topic, msgtype, typestore=STORE)
            for k, obj in enumerate(objs):
                w.write(conn, round((k + 1) * DT * 1e9), bytes(STORE.serialize_cdr(obj, msgtype)))

    names = [n for n, d in STORE.fielddefs[msgtype][1] if d[0] == 4]
    nested = [(n, d[1]) for n, d in STORE.fielddefs[msgtype][1] if d[0] == 2 and n != "header"]

    def read_rosbags() -> None:
        cols: dict[str, list] = {}
        t: list[float] = []
        with AnyReader([path]) as reader:
            for conn, _, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                for n in names:
                    cols.setdefault(n, []).append(getattr(msg, n)[0])
                for n, sub in nested:
                    part = getattr(msg, n)
                    for f, d in STORE.fielddefs[sub][1]:
                        if d[0] == 4:
                            cols.setdefault(f"{n}.{f}", []).append(getattr(part, f)[0])
        arrays = {k: np.asarray(v) for k, v in cols.items()}
        assert len(t) == n_samples and all(len(a) == n_samples for a in arrays.values())

    tw = _timed(write_rosbags, 1)
    tr = _timed(read_rosbags, 1)
    size = sum(f.stat().st_size for f in path.iterdir())
    rows.append(("rosbags, 1 msg/sample", n_samples / tw, n_samples / tr, size))
    return rows


def bench_cdr(msgtype: str) -> tuple[float, float, float, float]:
    """Encode/decode time per sample [us]: ours (100-sample block) vs rosbags (1-sample message)."""
    block = _blocks(msgtype, 100, 100)[0]
    single = _to_rosbags(msgtype, _blocks(msgtype, 1, 1)[0])
    enc, dec = cdr.default_codec().encoder(msgtype), cdr.default_codec().decoder(msgtype)
    data = enc(block)
    raw = bytes(STORE.serialize_cdr(single, msgtype))
    reps = 2000
    ours_enc = _timed(lambda: [enc(block) for _ in range(reps)]) / reps / 100 * 1e6
    ours_dec = _timed(lambda: [dec(data) for _ in range(reps)]) / reps / 100 * 1e6
    theirs_enc = _timed(lambda: [STORE.serialize_cdr(single, msgtype) for _ in range(reps)]) / reps * 1e6
    theirs_dec = _timed(lambda: [STORE.deserialize_cdr(raw, msgtype) for _ in range(reps)]) / reps * 1e6
    return ours_enc, ours_dec, theirs_enc, theirs_dec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="recording length at 1 kHz [s]")
    args = parser.parse_args()
    n_samples = round(args.seconds / DT)
    warnings.simplefilter("ignore")
    print(f"bag throughput, {n_samples} samples at 1 kHz per stream ({args.seconds:g} s), zstd chunks")
    print(f"{'stream':<22}{'path':<24}{'write [samples/s]':>19}{'read [samples/s]':>18}{'bag [kB]':>10}")
    ratios = []
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmp:
        for topic, msgtype in TYPES.items():
            rows = bench_topic(topic, msgtype, n_samples, Path(tmp))
            for label, w, r, size in rows:
                print(f"{msgtype.split('/')[-1]:<22}{label:<24}{w:>19,.0f}{r:>18,.0f}{size / 1000:>10,.0f}")
            ours, theirs = rows[0], rows[-1]
            ratios.append((msgtype, ours[1] / theirs[1], ours[2] / theirs[2]))
    print()
    for msgtype, rw, rr in ratios:
        ok = "ok" if min(rw, rr) >= 5 else "BELOW TARGET"
        print(f"{msgtype.split('/')[-1]}: ours/rosbags  write x{rw:.1f}  read x{rr:.1f}  (target >= 5x: {ok})")
    print()
    print(f"{'CDR per sample [us]':<22}{'ours enc':>10}{'ours dec':>10}{'rosbags enc':>13}{'rosbags dec':>13}")
    for msgtype in TYPES.values():
        e, d, te, td = bench_cdr(msgtype)
        print(f"{msgtype.split('/')[-1]:<22}{e:>10.3f}{d:>10.3f}{te:>13.2f}{td:>13.2f}")


if __name__ == "__main__":
    main()
