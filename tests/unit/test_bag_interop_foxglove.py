"""Foxglove's own npm libraries decode our bags with our reader's values, exactly.

tests/js/decode_bag.mjs reads a bag's .mcap with @mcap/core (+ @mcap/support's decompress handlers) and
decodes every message with @foxglove/rosmsg + @foxglove/rosmsg2-serialization from the schema text stored in
the file -- the path the Foxglove app takes. Its JSON is compared field by field (floats exactly) with our
reader's ``read_messages`` for a live-like bag (BagWriter, as the recorder writes), a batch bag
(``write_run_bag``), a campaign bag (``run_campaign``) and an unblocked bag (``analysis unblock``, through
analysis.cli.main in this process), and on the rosbag2-faithful fixture (tests/fixtures_rosbag2.py); all of them
decoded by one node process. The npm packages are installed once from
tests/js/package-lock.json (``npm ci``) into tests/js/node_modules."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

JS = Path(__file__).resolve().parents[1] / "js"
_STAMP = JS / "node_modules" / ".rig_sim_lock_sha256"


def npm_installed() -> Path:
    """Install tests/js's npm packages from package-lock.json (``npm ci``) unless already done; the js dir.

    Skips the calling test only when node or npm is not on PATH (CI has both)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.skip("node/npm not on PATH: Foxglove's npm libraries cannot run (install Node.js >= 18)")
    want = hashlib.sha256((JS / "package-lock.json").read_bytes()).hexdigest()
    if not _STAMP.exists() or _STAMP.read_text() != want:
        proc = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"], cwd=JS,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"npm ci in {JS} failed:\n{proc.stdout}\n{proc.stderr}"
        _STAMP.write_text(want)
    return JS


def foxglove_decode(*mcap_files: Path) -> list[dict]:
    """The JSON of tests/js/decode_bag.mjs per .mcap file (every message decoded by Foxglove's libraries), all
    files in one node process (its start and the wasm decompressors' load are most of a small file's cost)."""
    js = npm_installed()
    proc = subprocess.run(["node", str(js / "decode_bag.mjs"), *map(str, mcap_files)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, f"decode_bag.mjs {mcap_files}: {proc.stderr}"
    out = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(out) == len(mcap_files), proc.stdout[-2000:]
    return out


def differences(ours: Any, theirs: Any, where: str = "", out: list[str] | None = None) -> list[str]:
    """Every place where ``ours`` (our reader's message: dicts, numpy arrays, scalars) differs from
    ``theirs`` (decode_bag.mjs's JSON: 64-bit integers as {"$int": "..."}); floats compared exactly."""
    out = [] if out is None else out
    if len(out) > 20:
        return out
    if isinstance(theirs, dict) and set(theirs) == {"$int"}:
        if isinstance(ours, (bool, np.bool_)) or not isinstance(ours, (int, np.integer)) or int(ours) != int(
                theirs["$int"]):
            out.append(f"{where}: ours {ours!r} != theirs {theirs['$int']} (64-bit integer)")
    elif isinstance(theirs, dict):
        if not isinstance(ours, dict):
            out.append(f"{where}: ours {type(ours).__name__} != theirs dict")
        elif set(ours) != set(theirs):
            out.append(f"{where}: fields ours {sorted(ours)} != theirs {sorted(theirs)}")
        else:
            for k in theirs:
                differences(ours[k], theirs[k], f"{where}.{k}", out)
    elif isinstance(theirs, list) and _equal_float_arrays(ours, theirs):
        pass
    elif isinstance(theirs, list):
        seq = list(ours) if isinstance(ours, (np.ndarray, list, tuple, bytes)) else None
        if seq is None or len(seq) != len(theirs):
            out.append(f"{where}: ours {ours!r:.80} != theirs array of {len(theirs)}")
        else:
            for i, (a, b) in enumerate(zip(seq, theirs, strict=True)):
                differences(a, b, f"{where}[{i}]", out)
    elif isinstance(theirs, bool):
        if not isinstance(ours, (bool, np.bool_)) or bool(ours) != theirs:
            out.append(f"{where}: ours {ours!r} != theirs {theirs!r}")
    elif isinstance(theirs, (int, float)):
        if isinstance(ours, (bool, np.bool_)) or not isinstance(ours, (int, float, np.integer, np.floating)):
            out.append(f"{where}: ours {ours!r} is not a number (theirs {theirs!r})")
        elif float(ours) != float(theirs) or (isinstance(theirs, int) and isinstance(ours, (int, np.integer))
                                               and int(ours) != theirs):
            out.append(f"{where}: ours {float(ours)!r} != theirs {theirs!r}")
    elif theirs is None:
        out.append(f"{where}: theirs null (not decoded), ours {ours!r:.80}")
    elif ours != theirs:
        out.append(f"{where}: ours {ours!r:.80} != theirs {theirs!r:.80}")
    return out


def _equal_float_arrays(ours: Any, theirs: list) -> bool:
    """``ours`` a float array equal, element by element and exactly, to ``theirs``, a list of plain JSON numbers
    (what the element-wise comparison below finds, in one numpy step; any other case goes element by element)."""
    if not (isinstance(ours, np.ndarray) and ours.dtype.kind == "f" and ours.ndim == 1 and ours.size == len(theirs)):
        return False
    if not all(type(v) in (int, float) for v in theirs):
        return False
    return bool(np.array_equal(ours, np.asarray(theirs, dtype=float)))


# ------------------------------------------------------------------------------------------------ the bags
def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _run_spec():
    from rig_sim.rig.description import TestSpec

    return TestSpec(test_id="fox", profile="sine", amplitude=0.01, frequency=3.0, duration=0.4, start_delay=0.05,
                    model="corner")


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    """name -> bag directory: live-like, batch, campaign (lean and full), unblocked, rosbag2's (Jazzy's layout)."""
    import sys

    from analysis.campaign import Campaign, load_campaign, run_campaign, run_id
    from analysis.cli import main as analysis_main
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bag_samples import write_sample_bag
    from fixtures_rosbag2 import write_rosbag2_bag

    d = tmp_path_factory.mktemp("fox")
    out = {"live": d / "live"}
    write_sample_bag(out["live"], blocks=8, n=50, chunk_size=16 * 1024)
    out["batch"] = write_run_bag(run_test(_run_spec(), load_vehicle()), d / "batch", 1_765_000_000_000_000_000, 50)
    root = Path(__file__).resolve().parents[2]
    c = load_campaign(root / "config" / "campaigns" / "paper_table3.yaml", n=1, seed=7, roads=1)  # one 0.6 s run
    doc = c.to_dict()
    doc["test"] = {**doc["test"], "duration": 0.6}
    doc["analysis"]["transient"] = 0.1
    table3 = root / "config" / "campaigns" / "paper_table3.yaml"
    # the paper's bag settings (record: metrics -- 0-length arrays for the channels not recorded --, no
    # compression), then full records with zstd chunks
    for name, over in (("campaign", {}), ("campaign_full", {"record": "full", "compression": "zstd"})):
        doc["bag"].update(keep_bags="all", block_size=200, **over)
        result = run_campaign(Campaign.from_dict(doc, "fox", table3.parent), d / name, workers=0, progress=False)
        assert not result.failures
        out[name] = d / name / "runs" / run_id(0, 0)
    out["unblocked"] = d / "unblocked"
    assert analysis_main(["unblock", str(out["batch"]), str(out["unblocked"])]) == 0
    out["jazzy"] = d / "jazzy"
    write_rosbag2_bag(out["jazzy"])
    return out


@pytest.fixture(scope="module")
def decoded(bags: dict[str, Path]) -> dict[str, dict]:
    """name -> decode_bag.mjs's JSON of that bag."""
    return dict(zip(bags, foxglove_decode(*(_mcap(b) for b in bags.values())), strict=True))


def check_equal(bag: Path, fox: dict) -> None:
    """Assert Foxglove's decode ``fox`` of ``bag`` equals our reader's, message by message."""
    from analysis.reader import open_bag

    assert fox["profile"] == "ros2"
    with open_bag(bag) as ours:
        assert set(fox["topics"]) == set(ours.topics)
        for name, t in fox["topics"].items():
            info = ours.topics[name]
            assert (t["type"], t["count"], t["indexed_count"]) == (info.type, info.count, info.count), name
            assert t["decoded"] == ours.decodable(name), (name, t.get("error"))
        decodable = [t for t in ours.topics if ours.decodable(t)]
        mine: dict[str, list] = {t: [] for t in decodable}
        for r in ours.read_messages(decodable):
            mine[r.topic].append(r)
        theirs: dict[str, list] = {t: [] for t in decodable}
        for m in fox["messages"]:
            if m["topic"] in theirs:
                theirs[m["topic"]].append(m)
        for topic in decodable:
            assert len(mine[topic]) == len(theirs[topic]) == ours.topics[topic].count, topic
            for i, (a, b) in enumerate(zip(mine[topic], theirs[topic], strict=True)):
                assert (a.log_time, a.publish_time) == (int(b["log_time"]), int(b["publish_time"])), (topic, i)
                diff = differences(a.msg, b["msg"], f"{topic}[{i}]")
                assert not diff, "\n".join(diff)
        assert {k: v for k, v in fox["metadata"].items()} == {k: dict(v) for k, v in ours.metadata.items()}


@pytest.mark.parametrize("name", ["live", "batch", "campaign", "campaign_full", "unblocked"])
def test_foxglove_libraries_decode_our_bag_with_equal_values(bags: dict[str, Path], decoded: dict[str, dict],
                                                            name: str) -> None:
    fox = decoded[name]
    check_equal(bags[name], fox)
    assert all(t["count"] > 0 for t in fox["topics"].values())
    n = sum(t["count"] for t in fox["topics"].values())
    assert n == len(fox["messages"]) and n > 5
    if name == "unblocked":  # one sample per message, as Foxglove's plots want them
        assert fox["topics"]["/suspension/sensors"]["count"] == 401


def test_comparison_can_fail(bags: dict[str, Path], decoded: dict[str, dict]) -> None:
    """The comparison sees a one-ulp change in one sample and a changed integer."""
    from analysis.reader import open_bag

    fox = decoded["live"]
    first = next(m for m in fox["messages"] if m["topic"] == "/suspension/sensors")
    with open_bag(bags["live"]) as ours:
        rec = next(ours.read_messages("/suspension/sensors"))
    assert not differences(rec.msg, first["msg"])
    msg = {**rec.msg, "acc_seat": rec.msg["acc_seat"].copy()}
    msg["acc_seat"][3] = np.nextafter(msg["acc_seat"][3], 2.0)
    assert differences(msg, first["msg"]) and differences({**rec.msg, "first_index": 1}, first["msg"])


def test_foxglove_libraries_read_the_rosbag2_fixture(bags: dict[str, Path], decoded: dict[str, dict]) -> None:
    """A bag as Jazzy's rosbag2 writes it: Foxglove decodes the same values as we do (Empty's 0-byte schema, the
    foreign mocap type from its stored definition); the `unknown` schema is not decodable by either."""
    fox = decoded["jazzy"]
    check_equal(bags["jazzy"], fox)
    assert not fox["topics"]["/vendor/status"]["decoded"] and fox["topics"]["/heartbeat"]["decoded"]
    assert fox["topics"]["/mocap/rigid_bodies"]["count"] == 6
