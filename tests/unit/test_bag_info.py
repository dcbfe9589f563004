"""``python -m analysis info BAG`` (and ``rig_sim bag info``): a bag's metadata as ``ros2 bag info`` prints it.

On our own bag (batch) the figures are checked against what the test is (samples, duration, status); on a bag
laid out as Jazzy's ``ros2 bag record -s mcap`` writes it (tests/fixtures_rosbag2.py) against what the
fixture wrote (topics, counts, types, times, compression, files).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fixtures_rosbag2 import MOCAP, UNKNOWN, write_rosbag2_bag

from analysis.cli import main as analysis_main
from analysis.info import bag_info, format_info
from rig_sim.apps.batch import main as batch_main
from rig_sim.paths import config_dir

STEP = config_dir() / "tests" / "step.yaml"


@pytest.fixture(scope="module")
def our_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("info") / "step"
    assert batch_main(["--test", str(STEP), "--set", "duration=1.2", "-o", str(bag), "--no-summary",
                       "--start-stamp", "1797866401123000000"]) == 0
    return bag


def test_our_bag(our_bag: Path) -> None:
    info = bag_info(our_bag)
    n = 1201  # 1.2 s at 1 kHz, both ends
    assert info.samples == {"/rig/actuator_state": n, "/suspension/sensors": n, "/suspension/state": n}
    assert info.duration_ns == 1_200_000_000 and info.start_ns == 1797866401123000000
    assert info.test["profile"] == "step" and info.status.startswith("finished")
    assert info.storage == "mcap" and info.ros_distro == "jazzy" and "MCAP chunks: zstd" in info.compression
    counts = {t.name: t.count for t in info.topics}
    assert counts["/rig/actuator_state"] == 25 and counts["/rig/test"] == 1  # 1201 samples in blocks of 50
    assert info.messages == sum(counts.values())
    qos = {t.name: t.qos for t in info.topics}
    assert qos["/rig/test"].startswith("reliable, transient_local")
    text = format_info(info)
    for line in ("Duration:          1.200000000s", "Storage id:        mcap",
                 "Topic information: Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: 25 | "
                 "Serialization Format: cdr", "Samples:           1201 on /rig/actuator_state",
                 "(1797866401.123000000)"):
        assert line in text, line
    assert "Test:              step: profile step, mode heave, 1.2 s planned" in text


@pytest.mark.parametrize(("compression", "files"), [("none", 1), ("zstd", 2)])
def test_a_jazzy_ros2_bag_record_bag(tmp_path: Path, compression: str, files: int) -> None:
    bag = tmp_path / "rosbag2_2025_12_10-21_33_20"
    topics = write_rosbag2_bag(bag, compression=compression, files=files)
    info = bag_info(bag)
    assert {t.name: (t.type, t.count) for t in info.topics} == {t.name: (t.type, len(t.messages)) for t in topics}
    assert any(t.type == MOCAP for t in info.topics) and any(t.type == UNKNOWN for t in info.topics)
    logs = [log for t in topics for log, _, _ in t.messages]
    assert info.start_ns == min(logs) and info.end_ns == max(logs)
    assert info.files == [f"{bag.name}_{k}.mcap" for k in range(files)]
    assert info.size_bytes == sum((bag / f).stat().st_size for f in info.files)
    assert info.compression.endswith(f"MCAP chunks: {compression}")
    status = next(t for t in info.topics if t.name == "/rig/status")
    assert status.count == 0 and info.status == ""  # recorded, never published
    text = format_info(info)
    assert "ROS Distro:        jazzy" in text and f"Messages:          {len(logs)}" in text


def test_a_bare_mcap_file_without_metadata_yaml(tmp_path: Path, our_bag: Path) -> None:
    one = tmp_path / "only.mcap"
    shutil.copy(next(our_bag.glob("*.mcap")), one)
    info = bag_info(one)
    assert info.duration_ns == 1_200_000_000 and info.samples["/suspension/sensors"] == 1201


def test_command_lines_and_a_bad_bag(tmp_path: Path, our_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # python -m rig_sim in its own process (its only test); python -m analysis info's own process is the README's
    r = subprocess.run([sys.executable, "-m", "rig_sim", "bag", "info", str(our_bag)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("Files:             step_0.mcap"), r.stderr
    assert analysis_main(["info", str(our_bag)]) == 0
    assert capsys.readouterr().out == r.stdout
    assert analysis_main(["info", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope" in err
