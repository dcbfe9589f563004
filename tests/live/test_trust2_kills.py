"""Crash-safe bag metadata, live: a recorder killed with SIGKILL, 5 times, and
a session killed with SIGKILL, 5 times, leave a metadata.yaml that parses and counts exactly what the MCAP file
holds (main: 0 messages, for the rest of time, after the recorder's SIGKILL)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from test_trust2_bag import assert_consistent  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _meta_count(bag: Path) -> int:
    try:
        return int(yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"])
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return -1


def _why_silent(rec: subprocess.Popen, log: Path) -> str:
    """What a recorder that wrote nothing had: its log, the graph as a listener sees it (did discovery fail, or
    the data path?), and the shared-memory ports of the domain (Fast DDS names them by their UDP port number)."""
    domain = int(os.environ["ROS_DOMAIN_ID"])
    with rosproc.listener("silent_probe") as (node, executor):
        rosproc.spin_until(executor, lambda: False, 2.0)  # only after a failure: 8 announcement periods to hear all
        graph = {t: ([i.node_name for i in node.get_publishers_info_by_topic(t)],
                     [i.node_name for i in node.get_subscriptions_info_by_topic(t)])
                 for t in ("/rig/actuator_state", "/rig/test")}
        nodes = node.get_node_names()
    base = 7400 + 250 * domain
    ports = sorted(f.name for f in Path("/dev/shm").glob("fastrtps_port*")
                   if f.name[13:].split("_")[0].isdigit() and base <= int(f.name[13:].split("_")[0]) < base + 250)
    return (f"recorder pid {rec.pid} (running: {rec.poll() is None}); nodes {nodes}; (publishers, subscribers) "
            f"{graph}; shm ports of domain {domain}: {ports}\n{log.read_text()[-3000:]}")


def _wait(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.05)
    return bool(cond())


def test_recorder_sigkill_five_times(ros_domain, tmp_path: Path) -> None:
    """Five recorders join a running test and are SIGKILLed once their metadata.yaml counts messages."""
    logs = {n: tmp_path / f"{n}.log" for n in ("rig", "suspension")}
    susp = rosproc.start("suspension", {}, log=logs["suspension"])
    # 120 s: longer than the five joins take on a loaded machine (a longer test costs the rig's pre-flight CPU)
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.005, "frequency": 2.0, "duration": 120.0,
                                "start_delay": 0.0, "autostart": True, "autostart_wait": 120.0,
                                "consumers": ["suspension"], "on_consumer_lost": "continue"}, log=logs["rig"])
    counts = []
    try:
        for run in range(5):
            bag = tmp_path / f"bag{run}"
            rec = rosproc.start("recorder", {"output": str(bag), "flush_interval": 0.1, "chunk_size": 16384},
                                log=tmp_path / f"recorder{run}.log")
            try:
                log = tmp_path / f"recorder{run}.log"
                assert _wait(lambda b=bag: _meta_count(b) > 200, 180.0), _why_silent(rec, log)
            finally:
                os.kill(rec.pid, signal.SIGKILL)
                rec.wait(10)
            counts.append(assert_consistent(bag))
    finally:
        rosproc.stop_all((rig, susp))
    assert len(counts) == 5 and min(counts) > 200, counts


@pytest.mark.slow  # five sessions, each with its own node start-ups (~10-30 s each on a loaded 2-core machine)
@pytest.mark.parametrize("run", range(5))
def test_session_sigkill_leaves_a_closed_bag(ros_domain, tmp_path: Path, run: int) -> None:
    """SIGKILL of the session: its children get SIGTERM from the kernel (PR_SET_PDEATHSIG), the recorder closes the
    bag. Main: the children ran on as orphans to the end of the test."""
    bag = tmp_path / "bag"
    # a 120 s test outlasts the waits below (60 s + 30 s): orphans running it to its end would fail them; a longer
    # one only costs the session's and the rig's pre-flight CPU
    sess = subprocess.Popen([sys.executable, "-m", "rig_sim.apps.session", "--test", str(ROOT / "config" / "tests" /
                             "sine.yaml"), "--set", "duration=120", "--output", str(bag), "--no-summary"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    recorder_log = bag.parent / f"{bag.name}_logs" / "recorder.log"
    try:
        assert _wait(lambda: _meta_count(bag) > 0, 240.0), recorder_log.read_text() if recorder_log.exists() else ""
    finally:
        sess.kill()
        sess.wait(10)
    assert _wait(lambda: "bag closed" in recorder_log.read_text(), 60.0), recorder_log.read_text()[-2000:]
    assert assert_consistent(bag) > 0
    # the rig was stopped by the signal the kernel sent it; it logs that at its next loop turn, which may come
    # after the recorder has closed the bag (the two react to the same signal independently)
    rig_log = bag.parent / f"{bag.name}_logs" / "rig.log"
    assert _wait(lambda: "stopped by SIGTERM" in rig_log.read_text(), 30.0), rig_log.read_text()[-2000:]


def test_the_rigs_count_of_a_killed_recorder_is_what_its_bag_holds(ros_domain, tmp_path: Path) -> None:
    """kill -9 of the recorder: the rig's report of it (its log's 'consumer lost ... recorder at sample N' and the
    status's consumer_written_index) is the next sample the bag holds. Main: the rig counted every sample the
    recorder had received, also those of the chunk in progress (here up to 1 s of samples) that the kill lost."""
    import re

    from rig_sim.bag.reader import Bag

    bag = tmp_path / "bag"
    logs = {n: tmp_path / f"{n}.log" for n in ("rig", "suspension", "recorder")}
    susp = rosproc.start("suspension", {}, log=logs["suspension"])
    # one chunk a second (flush_interval; a chunk never fills first at 64 MiB): the kill falls between two
    rec = rosproc.start("recorder", {"output": str(bag), "flush_interval": 1.0, "chunk_size": 64 << 20},
                        log=logs["recorder"])
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.005, "frequency": 2.0, "duration": 120.0,
                                "start_delay": 0.0, "autostart": True, "autostart_wait": 120.0,
                                "consumers": ["suspension", "recorder"], "on_consumer_lost": "continue",
                                "consumer_timeout": 1.0}, log=logs["rig"])
    try:
        meta = bag / "metadata.yaml"
        # two chunks in the bag, and the kill at least 0.3 s after the last one's metadata.yaml: the recorder's
        # progress report of that chunk has long reached the rig, and its next chunk holds >= 0.3 s of samples
        assert _wait(lambda: _meta_count(bag) > 40 and time.time() - meta.stat().st_mtime > 0.3, 180.0), \
            logs["recorder"].read_text()[-3000:]
        os.kill(rec.pid, signal.SIGKILL)
        rec.wait(10)
        line = re.compile(r"consumer lost.*recorder at sample (\d+)")
        assert _wait(lambda: line.search(logs["rig"].read_text()) is not None, 60.0), logs["rig"].read_text()[-3000:]
        reported = int(line.search(logs["rig"].read_text()).group(1))
    finally:
        rosproc.stop_all((rig, susp))
    assert_consistent(bag)
    held = Bag(bag)
    try:
        index = held.read("/rig/actuator_state").index
    finally:
        held.close()
    assert index[0] == 0 and len(index) == index[-1] + 1  # every sample from the first, none missing
    assert reported == index[-1] + 1, (reported, index[-1] + 1, logs["rig"].read_text()[-1500:])
