"""Fuzzing the reader: >= 500 damaged copies of a small bag -- 0 hangs, 0 crashes but BagError, 0 silent wrong reads.

Mutations (hypothesis, derandomized so CI runs the same cases): truncation at any byte, a flipped bit, a random
overwrite of 1..64 bytes, a duplicated chunk (with its message indexes) inserted at a record boundary. Each
mutant is opened and read completely (every topic's stream, every message, the metadata records). Allowed
outcomes: a :class:`BagError`; the reference content; a different content *with* a :class:`BagWarning`. A
different content without a warning is a silent wrong read; any other exception a crash; more than 10 s a hang.
"""

from __future__ import annotations

import signal
import sys
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bag_samples import write_sample_bag

from rig_sim.bag.reader import BagError, BagWarning, open_bag

MUTANTS = 520
OUTCOMES: Counter = Counter()


def _snapshot(path: Path) -> object:
    with open_bag(path) as bag:
        topics = {t: (i.type, i.count) for t, i in bag.topics.items()}
        streams = {}
        for topic, s in bag.read_many().items():
            fields = {k: (v.tobytes() if v.dtype != object else repr(v.tolist())) for k, v in s.fields.items()}
            streams[topic] = (len(s), s.t_ns.tobytes(), s.index.tobytes(), s.log_time.tobytes(), fields)
        messages = [(r.topic, r.log_time, r.publish_time, _canon(r.msg)) for r in bag.read_messages()]
        return topics, streams, messages, dict(bag.metadata)


def _canon(value: object) -> object:
    """A message as comparable plain data: arrays as (dtype, shape, bytes) -- exact, and ~50x cheaper than repr()."""
    if isinstance(value, dict):
        return tuple((k, _canon(v)) for k, v in value.items())
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes() if value.dtype != object else repr(value.tolist()))
    if isinstance(value, (list, tuple)):
        return tuple(_canon(v) for v in value)
    return (type(value).__name__, value)


class _Hang(Exception):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Hang()


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> tuple[bytes, object, list[tuple[int, int]], Path]:
    d = tmp_path_factory.mktemp("fuzz")
    write_sample_bag(d / "bag", blocks=6, n=20, chunk_size=3000)
    mcap_file = d / "bag" / "bag_0.mcap"
    data = mcap_file.read_bytes()
    with open(mcap_file, "rb") as fh:
        chunks = [(c.chunk_start_offset, c.chunk_length + c.message_index_length)
                  for c in make_reader(fh).get_summary().chunk_indexes]
    assert len(chunks) >= 4
    with warnings.catch_warnings():
        warnings.simplefilter("error", BagWarning)  # the undamaged file reads without any warning
        reference = _snapshot(mcap_file)
    return data, reference, sorted(chunks), d / "mutant.mcap"


def _mutate(data: bytes, chunks: list[tuple[int, int]], kind: str, a: int, b: int, blob: bytes) -> bytes:
    size = len(data)
    if kind == "truncate":
        return data[: a % size]
    if kind == "flip":
        pos = a % size
        return data[:pos] + bytes([data[pos] ^ (1 << (b % 8))]) + data[pos + 1 :]
    if kind == "overwrite":
        pos = a % size
        return data[:pos] + blob + data[pos + len(blob) :]
    start, length = chunks[a % len(chunks)]
    copy = data[start : start + length]
    boundaries = [s for s, _ in chunks] + [chunks[-1][0] + chunks[-1][1]]
    at = boundaries[b % len(boundaries)]
    return data[:at] + copy + data[at:]


def test_fuzz_mutants(sample) -> None:
    data, reference, chunks, path = sample
    OUTCOMES.clear()
    failures: list[str] = []

    @settings(max_examples=MUTANTS, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(kind=st.sampled_from(["truncate", "flip", "overwrite", "dup"]), a=st.integers(0, 2**31),
           b=st.integers(0, 2**31), blob=st.binary(min_size=1, max_size=64))
    def one(kind: str, a: int, b: int, blob: bytes) -> None:
        mutant = _mutate(data, chunks, kind, a, b, blob)
        path.write_bytes(mutant)
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(10)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    got = _snapshot(path)
                except BagError:
                    OUTCOMES[f"{kind}: BagError"] += 1
                    return
            warned = any(issubclass(w.category, BagWarning) for w in caught)
            if got == reference:
                OUTCOMES[f"{kind}: same content"] += 1
            elif warned:
                OUTCOMES[f"{kind}: different content, warned"] += 1
            else:
                OUTCOMES[f"{kind}: SILENT WRONG READ"] += 1
                failures.append(f"silent wrong read: {kind} a={a} b={b} blob={blob!r}")
        except _Hang:
            OUTCOMES[f"{kind}: HANG"] += 1
            failures.append(f"hang: {kind} a={a} b={b}")
        except Exception as exc:  # a crash that is not a BagError
            OUTCOMES[f"{kind}: CRASH"] += 1
            failures.append(f"crash {type(exc).__name__}: {exc} ({kind} a={a} b={b} blob={blob!r})")
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)

    one()
    total = sum(OUTCOMES.values())
    print(f"\n{total} mutants: " + ", ".join(f"{k} {v}" for k, v in sorted(OUTCOMES.items())))
    assert total >= 500
    assert not failures, failures[:10]
    assert all(OUTCOMES[f"{k}: same content"] + OUTCOMES[f"{k}: BagError"] + OUTCOMES[f"{k}: different content, warned"]
               > 0 for k in ("truncate", "flip", "overwrite", "dup"))
