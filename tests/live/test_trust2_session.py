"""``session`` live: a child that dies mid-test ends the session at once with its reason; a
double Ctrl-C ends it as one does (every process cleanly, exit 0, the summary written)."""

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

ROOT = Path(__file__).resolve().parents[2]
SINE = str(ROOT / "config" / "tests" / "sine.yaml")


def _children(pid: int) -> dict[str, int]:
    """Node name -> pid of the session's children (from /proc)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmd = Path(f"/proc/{child}/cmdline").read_bytes().decode(errors="replace")
            for name in ("suspension", "recorder", "rig", "foxglove"):
                if f"/{name}\0" in cmd or f"{name}_node" in cmd:
                    out[name] = int(child)
    return out


def _running(bag: Path) -> bool:
    """The bag holds sensor blocks: the test runs and the suspension computes it (what a summary needs)."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
        return counts.get("/suspension/sensors", 0) >= 20
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return False


def _session(bag: Path, *extra: str) -> subprocess.Popen:
    """A session of a 120 s test: it outlasts every wait of the tests (a session that waited for the test's end
    would fail them); a longer one only costs the session's and the rig's pre-flight CPU."""
    return subprocess.Popen([sys.executable, "-m", "rig_sim.apps.session", "--test", SINE, "--set", "duration=120",
                             "--output", str(bag), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)


def _wait(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.05)
    return bool(cond())


@pytest.mark.slow  # a session's start-up (~10-30 s on a loaded machine)
def test_a_child_that_dies_ends_the_session_with_its_reason(ros_domain, tmp_path: Path) -> None:
    """Main: the session waited for the rig (to the end of its test) and then showed only the exit codes."""
    bag = tmp_path / "bag"
    sess = _session(bag, "--no-summary")
    try:
        assert _wait(lambda: _running(bag), 240.0)
        os.kill(_children(sess.pid)["suspension"], signal.SIGKILL)
        t0 = time.monotonic()
        out, err = sess.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if sess.poll() is None:
            sess.kill()
    assert sess.returncode == 1 and "suspension exited early (exit code -9)" in err, (out, err)
    assert took < 30.0, took  # at once: not after the rig's 600 s test


@pytest.mark.slow  # a session's start-up and its summary
def test_a_double_ctrl_c_ends_cleanly_with_the_summary(ros_domain, tmp_path: Path) -> None:
    """Item 12: main exited 1 (documented 0) and wrote no summary."""
    bag = tmp_path / "bag"
    sess = _session(bag)
    try:
        assert _wait(lambda: _running(bag), 240.0)
        sess.send_signal(signal.SIGINT)
        rig_log = tmp_path / "bag_logs" / "rig.log"
        assert _wait(lambda: "stopped by SIGINT" in rig_log.read_text(), 60.0)  # the first was handled
        sess.send_signal(signal.SIGINT)  # the second press
        out, err = sess.communicate(timeout=180)
    finally:
        if sess.poll() is None:
            sess.kill()
    assert sess.returncode == 0, (out, err)
    assert "every process ended cleanly" in out and (tmp_path / "bag_summary" / "summary.html").exists(), (out, err)
