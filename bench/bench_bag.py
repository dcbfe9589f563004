"""Bag write + read on campaign-like bags: this code beside an older commit's, and beside zstd's own speed.

A *campaign-like bag* is what ``analysis campaign`` writes per run (config/campaigns/paper_table3.yaml's bag
settings): one 10 s test at 1 kHz (corner model, class C road at 20 m/s), topics /rig/test, /rig/status,
/suspension/sensors, /suspension/state in blocks of 1000 samples, written by ``rig_sim.recording.write_run_bag``
and read back as the metrics do (``open_bag(path, strict=True).read_many()``).

*The older code* is taken from git (``--old``, default :data:`OLD_COMMIT`, the cdr.py codec + hand MCAP scanner):
its ``rig_sim/bag/*.py`` and ``analysis/reader.py`` are written by ``git show`` into a temporary directory as the
package ``old_rig_sim_bag`` (imports renamed) and driven by main's ``write_run_bag`` logic (a message dict per
block, each encoded and written: :func:`write_run_bag_dicts`, kept here); nothing of it is in the package. Fair:
both sides run the same number of repeats, interleaved (old, new, new, old...), on the same RunResult; the medians
are compared. A line gives zstd with ``threads=2`` on the same chunks, for reference only (the writer and the target
use zstd's single-threaded speed).

*The limit*: the uncompressed chunk bytes of the new bag, compressed (and decompressed) chunk by chunk by
``zstandard`` at the writer's level -- the time no writer can beat. Write MB/s and read MB/s are the same
uncompressed bytes over the whole write (incl. serialisation, metadata, the file) or read (incl. decoding
into per-sample arrays). A table of zstd levels on the same bytes justifies the default level.

``--keep-heap``: glibc keeps freed memory for reuse (``analysis.campaign.executor.keep_heap``), as the campaign's
workers do -- without it (the default) each side also pays page faults for memory the other side freed.

Run: ``python bench/bench_bag.py [--repeats 15] [--old <commit>] [--compression zstd] [--keep-heap]
[--no-block-codec]``.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import types
import warnings
import zlib
from pathlib import Path

import zstandard

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mcap.writer  # noqa: E402
from mcap.records import Chunk  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402

import rig_sim.recording as batch  # noqa: E402
from rig_sim.bag import checksum  # noqa: E402
from rig_sim.bag.chunks import decompress  # noqa: E402
from rig_sim.bag.reader import open_bag  # noqa: E402
from rig_sim.bag.writer import parse_compression  # noqa: E402
from rig_sim.engine.run import run_test  # noqa: E402
from rig_sim.model.params import load_vehicle  # noqa: E402
from rig_sim.rig.description import TestSpec  # noqa: E402

OLD_COMMIT = "ba73c4a"  # the reference of docs/performance.md's bag figures (cdr.py codec + hand MCAP scanner)
OLD_FILES = ["rig_sim/bag/__init__.py", "rig_sim/bag/cdr.py", "rig_sim/bag/qos.py", "rig_sim/bag/typesys.py",
             "rig_sim/bag/writer.py"]
TOPICS = ["/rig/test", "/rig/status", "/suspension/sensors", "/suspension/state"]
BLOCK = 1000


def load_old(commit: str, tmp: Path) -> types.SimpleNamespace:
    """main's bag writer and reader as the package ``old_rig_sim_bag`` in ``tmp`` (from ``git show``)."""
    pkg = tmp / "old_rig_sim_bag"
    pkg.mkdir()
    for name in [*OLD_FILES, "analysis/reader.py"]:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{name}"], check=True, capture_output=True,
                              text=True).stdout
        out = pkg / ("reader.py" if name == "analysis/reader.py" else Path(name).name)
        out.write_text(text.replace("rig_sim.bag", "old_rig_sim_bag"))
    sys.path.insert(0, str(tmp))
    writer = importlib.import_module("old_rig_sim_bag.writer")
    qos = importlib.import_module("old_rig_sim_bag.qos")
    return types.SimpleNamespace(writer=writer, reader=importlib.import_module("old_rig_sim_bag.reader"),
                                 cdr=importlib.import_module("old_rig_sim_bag.cdr"), qos=qos)


def write_run_bag_dicts(result, path: Path, start_ns: int, block_size: int, include, compression: str,
                        writer_cls, offered, encode) -> None:
    """main's ``write_run_bag`` (before this issue's in-place encoding): one message dict per block, each encoded
    by ``encode`` and written with ``writer_cls.write``; topics offered with ``offered(q)``."""
    from rig_sim import streams, topics

    spec = result.spec
    wanted = set(include)
    period_ns = streams.period_ns(spec.sample_period)
    sp = spec.sample_period
    with writer_cls(path, compression=compression) as bag:
        for name, (msgtype, q) in topics.RECORDED.items():
            if name in wanted:
                bag.add_topic(name, msgtype, [offered(q)])

        def put(topic: str, msg: dict, log_ns: int) -> None:
            bag.write(topic, encode(bag.topics[topic].msgtype, msg), log_ns)

        desc = {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns)}
        bag.write_metadata("rig_sim.test", streams.metadata_record(desc))
        put(topics.TEST, desc, start_ns)
        put(topics.STATUS, batch.status_dict("running", f"test {spec.test_id} started: {spec.profile}, "
                                             f"{spec.duration} s", spec.test_id, start_ns, 0, sp), start_ns)
        n = result.n
        for i0 in range(0, n, block_size):
            i1 = min(i0 + block_size, n)
            sl = slice(i0, i1)
            log_ns = start_ns + (i1 - 1) * period_ns
            put(topics.SENSORS, streams.sensor_frame_dict(start_ns, i0, sp, batch._block(result.sensors, sl)), log_ns)
            put(topics.STATE, streams.suspension_state_dict(start_ns, i0, sp, batch._block(result.suspension, sl)),
                log_ns)
        end_ns = start_ns + max(n - 1, 0) * period_ns
        put(topics.STATUS, batch.status_dict("finished", f"test {spec.test_id} completed", spec.test_id, end_ns, n,
                                             sp), end_ns)


def write_bag(result, path: Path, compression: str, side: str, old: types.SimpleNamespace) -> None:
    """The campaign bag: "new" this tree's ``write_run_bag``; "old" main's writer, QoS and cdr codec (a message
    dict per block, each encoded and written: :func:`write_run_bag_dicts`)."""
    if side == "old":
        saved = mcap.writer.zlib
        mcap.writer.zlib = zlib  # main's mcap writer had the standard zlib's crc32 (this tree: zlib-ng's)
        try:
            write_run_bag_dicts(result, path, 10**18, BLOCK, TOPICS, compression, old.writer.BagWriter,
                                lambda q: old.qos.Qos(**q), old.cdr.encode)
        finally:
            mcap.writer.zlib = saved
        return
    batch.write_run_bag(result, path, 10**18, BLOCK, include=TOPICS, compression=compression)


def read_bag(path: Path, old: types.SimpleNamespace | None) -> int:
    opener = old.reader.open_bag if old is not None else open_bag
    with opener(path, strict=True) as bag:
        streams = bag.read_many(list(bag.topics))
    return sum(len(s) for s in streams.values())


def chunk_bytes(path: Path) -> list[bytes]:
    """The uncompressed records of every chunk of the bag's MCAP file."""
    mcap_file = next(path.glob("*.mcap"))
    with open(mcap_file, "rb") as fh:
        return [decompress(mcap_file, r, 0) for r in StreamReader(fh, emit_chunks=True).records
                if isinstance(r, Chunk)]


def timed(fn) -> float:
    """CPU time [s] of ``fn()`` (this process: the 2 cores are shared, wall time swings with the neighbours' load).

    No ``gc.collect()`` before: a collection returns freed memory to the OS and the next run pays its page faults
    again (+1-2 ms per write or read measured); a campaign writes its bags back to back, memory warm.
    """
    gc.disable()
    try:
        t0 = time.process_time()
        fn()
        return time.process_time() - t0
    finally:
        gc.enable()


def zstd_speeds(chunks: list[bytes], level: int, repeats: int) -> tuple[float, float, float]:
    """(compress MB/s, decompress MB/s, ratio) of zstandard on ``chunks`` at ``level`` (median of repeats)."""
    comp = zstandard.ZstdCompressor(level=level)
    total = sum(len(c) for c in chunks)
    packed = [comp.compress(c) for c in chunks]
    dec = zstandard.ZstdDecompressor()
    tc = statistics.median(timed(lambda: [comp.compress(c) for c in chunks]) for _ in range(repeats))
    td = statistics.median(timed(lambda: [dec.decompress(p) for p in packed]) for _ in range(repeats))
    return total / tc / 1e6, total / td / 1e6, total / sum(len(p) for p in packed)


def write_floor(chunks: list[bytes], metadata_yaml: bytes, level: int, repeats: int, tmp: Path) -> dict[str, float]:
    """Median CPU times [s] of the floor of any bag writer on this machine, interleaved with zstd alone.

    "zstd": the chunks compressed, nothing else (the target's reference); "floor": a new bag directory, each chunk's
    CRC-32 and zstd, the compressed bytes written to a new file, metadata.yaml written twice (at open and at close,
    as rosbag2 and our writer do) -- no MCAP records, no serialisation, no layout; "floor + copy": the same with the
    uncompressed bytes first copied once into a chunk buffer (the least any writer does to lay samples out that it
    did not produce itself in the bag's byte layout).
    """
    comp = zstandard.ZstdCompressor(level=level)
    raw = sum(len(c) for c in chunks)

    def zstd_only() -> None:
        for c in chunks:
            comp.compress(c)

    def floor(i: int, copy: bool) -> None:
        bag = tmp / f"floor_{int(copy)}_{i}"
        bag.mkdir()
        buf = bytearray(max(len(c) for c in chunks)) if copy else None
        with open(bag / "floor.mcap", "wb") as fh:
            for c in chunks:
                data: bytes | memoryview = c
                if buf is not None:
                    view = memoryview(buf)[:len(c)]
                    view[:] = c
                    data = view
                checksum.crc32(data)
                fh.write(comp.compress(data))
        (bag / "metadata.yaml").write_bytes(metadata_yaml)
        (bag / "metadata.yaml").write_bytes(metadata_yaml)

    times: dict[str, list[float]] = {"zstd": [], "floor": [], "floor + copy": []}
    for i in range(repeats):
        times["zstd"].append(timed(zstd_only))
        times["floor"].append(timed(lambda i=i: floor(i, False)))
        times["floor + copy"].append(timed(lambda i=i: floor(i, True)))
    assert raw > 0
    return {k: statistics.median(v) for k, v in times.items()}


def zstd_threaded(chunks: list[bytes], level: int, repeats: int) -> tuple[float, float]:
    """(CPU s, wall s) of zstandard with ``threads=2`` compressing ``chunks`` (median of repeats)."""
    comp = zstandard.ZstdCompressor(level=level, threads=2)
    cpu, wall = [], []
    for _ in range(repeats):
        w0 = time.perf_counter()
        cpu.append(timed(lambda: [comp.compress(c) for c in chunks]))
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall)


def codec_speeds(path: Path, repeats: int) -> list[tuple[str, float, float, float, float]]:
    """Per block type of the bag: (type, rosbags encode, ours, rosbags decode, ours) [ms per bag], medians.

    rosbags' side is what the codec would cost without :mod:`rig_sim.bag.blockcodec`: dict -> message object ->
    ``serialize_cdr`` -> bytes, and ``deserialize_cdr`` (the object the reader's plan reads); ours: ``encode`` of
    the dict and ``decode_flat``.
    """
    from rig_sim.bag import serde, typesys
    store = typesys.typestore()
    ref = serde.Codec(store)
    ref.block_codec = lambda msgtype: None  # type: ignore[method-assign]  # rosbags only
    out = []
    with open_bag(path) as bag:
        for topic in bag.topics:
            msgtype = bag.topics[topic].type
            fast = serde.default_codec().block_codec(msgtype)
            if fast is None:
                continue
            data = [d for _, _, _, d in bag.raw_messages([topic])]
            msgs = [ref.decode(msgtype, d) for d in data]

            def med(fn) -> float:
                return statistics.median(timed(fn) for _ in range(repeats)) * 1e3
            t, f, ms, ds = msgtype, fast, msgs, data
            out.append((t.rsplit("/", 1)[1],
                        med(lambda t=t, ms=ms: [ref.encode(t, m) for m in ms]),
                        med(lambda f=f, ms=ms: [f.encode(m) for m in ms]),
                        med(lambda t=t, ds=ds: [store.deserialize_cdr(d, t) for d in ds]),
                        med(lambda f=f, ds=ds: [f.decode_flat(d) for d in ds])))
    return out


def crc_speeds(chunks: list[bytes], repeats: int) -> tuple[float, float]:
    """(zlib.crc32, zlib-ng crc32) [MB/s] on the chunk bytes."""
    from rig_sim.bag.checksum import crc32
    total = sum(len(c) for c in chunks)
    return tuple(total / statistics.median(timed(lambda f=f: [f(c) for c in chunks]) for _ in range(repeats)) / 1e6
                 for f in (zlib.crc32, crc32))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeats", type=int, default=15, help="runs of each side (the same for both)")
    ap.add_argument("--old", default=OLD_COMMIT, help="git commit of main's code to compare with")
    ap.add_argument("--compression", default="zstd", help="bag compression of the new side (main: zstd level 3)")
    ap.add_argument("--seconds", type=float, default=10.0, help="test duration [s] (campaign: 10 s)")
    ap.add_argument("--keep-heap", action="store_true",
                    help="glibc keeps freed memory (analysis.campaign.executor.keep_heap), as a campaign worker does")
    ap.add_argument("--no-block-codec", action="store_true",
                    help="the new side with rosbags' serde for the block types too (what rig_sim.bag.blockcodec saves)")
    args = ap.parse_args()
    if args.keep_heap:
        from analysis.campaign.executor import keep_heap

        print(f"keep_heap (as campaign workers): {'set' if keep_heap() else 'not available'}")
    if args.no_block_codec:
        from rig_sim.bag import serde
        serde.Codec.block_codec = lambda self, msgtype: None  # type: ignore[method-assign]
    warnings.simplefilter("ignore")
    spec = TestSpec(test_id="bench", profile="iso_shaping", road_class="C", speed=20.0, duration=args.seconds,
                    start_delay=0.0, model="corner", seed=1)
    result = run_test(spec, load_vehicle())
    method, level = parse_compression(args.compression)
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmpdir:
        tmp = Path(tmpdir)
        old = load_old(args.old, tmp)
        sides = ("old", "new")
        times: dict[str, list[float]] = {f"{s} {op}": [] for s in sides for op in ("write", "read")}
        walls: dict[str, list[float]] = {s: [] for s in sides}
        samples = {}
        for i in range(args.repeats):
            for side in sides if i % 2 == 0 else sides[::-1]:  # interleaved: old, new, new, old, ...
                o = old if side == "old" else None
                path = tmp / f"{side}_bag_{i}"  # a new bag each time, as a campaign writes them
                spec_c = method if side == "old" else args.compression
                w0 = time.perf_counter()
                times[f"{side} write"].append(timed(lambda p=path, s=side, c=spec_c: write_bag(result, p, c, s, old)))
                walls[side].append(time.perf_counter() - w0)
                times[f"{side} read"].append(timed(lambda p=path, o=o, s=side: samples.__setitem__(s, read_bag(p, o))))
        assert samples["old"] == samples["new"], samples
        med = {k: statistics.median(v) for k, v in times.items()}
        chunks = chunk_bytes(tmp / "new_bag_0")
        raw = sum(len(c) for c in chunks)
        size = {s: sum(f.stat().st_size for f in (tmp / f"{s}_bag_0").iterdir()) for s in sides}
        print(f"campaign-like bag: {args.seconds:g} s at 1 kHz, corner model, topics {TOPICS}, blocks of {BLOCK}; "
              f"{raw / 1e6:.2f} MB uncompressed chunk records in {len(chunks)} chunks; {args.repeats} runs per side, "
              "interleaved, median CPU times of this process")
        print(f"old = main @ {args.old} (compression {method}{' level 3' if method == 'zstd' else ''}); "
              f"new = this tree (compression {args.compression}{f' = level {level}' if method == 'zstd' else ''})")
        print(f"\n{'':10s}{'write [ms]':>12s}{'read [ms]':>12s}{'write+read [ms]':>17s}{'write [MB/s]':>14s}"
              f"{'read [MB/s]':>13s}{'bag [MB]':>10s}{'write wall [ms]':>17s}")
        for side in sides:
            w, r = med[f"{side} write"], med[f"{side} read"]
            print(f"{side:10s}{w * 1e3:12.2f}{r * 1e3:12.2f}{(w + r) * 1e3:17.2f}{raw / w / 1e6:14.0f}"
                  f"{raw / r / 1e6:13.0f}{size[side] / 1e6:10.2f}{statistics.median(walls[side]) * 1e3:17.2f}")
        speedup = (med["old write"] + med["old read"]) / (med["new write"] + med["new read"])
        print(f"\nwrite + read: new is x{speedup:.2f} main's (target >= 2)")
        if method == "zstd":
            zc, zd, ratio = zstd_speeds(chunks, level, args.repeats)
            w_speed, r_speed = raw / med["new write"] / 1e6, raw / med["new read"] / 1e6
            print(f"zstd level {level} alone on the same bytes (1 thread): compress {zc:.0f} MB/s, decompress "
                  f"{zd:.0f} MB/s, ratio {ratio:.2f}")
            print(f"new write = {100 * w_speed / zc:.0f} % of zstd's compression speed (target >= 60 %); "
                  f"new read = {100 * r_speed / zd:.0f} % of its decompression speed")
            write_min = raw / zc / 1e6
            print(f"  (60 % of zstd's speed = a whole write in {write_min / 0.6 * 1e3:.2f} ms; zstd alone takes "
                  f"{write_min * 1e3:.2f} ms of the {med['new write'] * 1e3:.2f} ms)")
            fl = write_floor(chunks, (tmp / "new_bag_0" / "metadata.yaml").read_bytes(), level, args.repeats, tmp)
            print("the floor of any writer here (interleaved with zstd alone: "
                  f"{fl['zstd'] * 1e3:.2f} ms, the 60 % budget {fl['zstd'] / 0.6 * 1e3:.2f} ms):")
            for name, what in (("floor", "zstd + CRC + new directory, file and metadata.yaml, no MCAP records"),
                               ("floor + copy", "the same + one copy of the bytes into a chunk buffer")):
                print(f"  {name:13s}{fl[name] * 1e3:6.2f} ms = {100 * fl['zstd'] / fl[name]:3.0f} % of zstd's speed "
                      f"({what})")
            tc_cpu, tc_wall = zstd_threaded(chunks, level, args.repeats)
            print(f"zstd with threads=2 on the same chunks (for reference, not used by the writer): "
                  f"{raw / tc_wall / 1e6:.0f} MB/s wall, {raw / tc_cpu / 1e6:.0f} MB/s per CPU-second")
            print(f"\n{'zstd level':>10s}{'compress [MB/s]':>17s}{'decompress [MB/s]':>19s}{'ratio':>8s}")
            for lvl in (-5, -1, 1, 2, 3, 6):
                c, d, q = zstd_speeds(chunks, lvl, max(3, args.repeats // 3))
                print(f"{lvl:>10d}{c:>17.0f}{d:>19.0f}{q:>8.2f}")
        zl, ng = crc_speeds(chunks, args.repeats)
        print(f"\nchunk CRC-32 on the same bytes: zlib {zl:.0f} MB/s, zlib-ng {ng:.0f} MB/s (rig_sim.bag.checksum): "
              f"{raw / zl * 1e3 / 1e6:.2f} vs {raw / ng * 1e3 / 1e6:.2f} ms per pass")
        print(f"\n{'block codec [ms/bag]':22s}{'rosbags enc':>12s}{'ours':>8s}{'x':>6s}{'rosbags dec':>13s}{'ours':>8s}"
              f"{'x':>6s}")
        rows = codec_speeds(tmp / "new_bag_0", args.repeats)
        for name, re_, oe, rd, od in rows:
            print(f"{name:22s}{re_:12.2f}{oe:8.2f}{re_ / oe:6.1f}{rd:13.2f}{od:8.2f}{rd / od:6.1f}")
        theirs, ours = sum(r[1] + r[3] for r in rows), sum(r[2] + r[4] for r in rows)
        if rows:
            print(f"encode + decode of the bag's block messages: rosbags {theirs:.2f} ms, block codec {ours:.2f} ms, "
                  f"x{theirs / ours:.1f} (the team's bar for a twin of a library: x2); it saves {theirs - ours:.2f} "
                  "ms of the new write+read")
        shutil.rmtree(tmp / "old_rig_sim_bag", ignore_errors=True)


if __name__ == "__main__":
    main()
