"""``ctl`` against a live rig: start waits for the test's first status, ``--wait`` reports a
fault with its reason and exit 3, unique test ids, and ``echo`` of a stream gets every block."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SINE = str(ROOT / "config" / "tests" / "sine.yaml")


class Rig:
    """A rig of the module's own (its ROS domain in ``env``) and its log."""

    def __init__(self, log: Path, env: dict[str, str]) -> None:
        self.log, self.env = log, env

    def mark(self) -> int:
        """Where the log is now: a test reads only what its own tests logged."""
        return len(self.log.read_text())

    def since(self, mark: int) -> str:
        return self.log.read_text()[mark:]


def ctl(rig: Rig, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rig_sim.ctl", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=rig.env)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory):
    """One rig for the tests that need *a* rig (what they test is ctl, not a fresh rig): each runs its tests one
    after the other with ids of their own and leaves the rig idle (its last test ended)."""
    from domains import claim_domain

    domain, fd = claim_domain()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    log = tmp_path_factory.mktemp("ctl_rig") / "rig.log"
    proc = rosproc.start("rig", {"consumers": ["nobody"]}, log=log, env=env)
    try:
        yield Rig(log, env)
    finally:
        rosproc.stop(proc)
        os.close(fd)


@pytest.fixture
def own_rig(ros_domain, tmp_path: Path):
    """A rig of this test's own: its stream's history (transient local) holds no block of another test."""
    log = tmp_path / "rig.log"
    proc = rosproc.start("rig", {"consumers": ["nobody"]}, log=log)
    try:
        yield Rig(log, os.environ.copy())
    finally:
        rosproc.stop(proc)


def test_start_follows_the_test_and_reports_its_fault(rig: Rig) -> None:
    """Main: 'test sine started', exit 0, the id 'sine' for every start, and a fault 0.66 s later unsaid."""
    first = ctl(rig, "start", SINE, "--set", "duration=1.0", "--set", "start_delay=0.0", "--wait", "--timeout", "60")
    assert first.returncode == 0 and "finished" in first.stdout, (first.stdout, first.stderr)
    faulty = ctl(rig, "start", SINE, "--set", "amplitude=0.5", "--run-into-limits", "--wait", "--timeout", "60")
    assert faulty.returncode == 3, (faulty.stdout, faulty.stderr)
    assert "ended in FAULT" in faulty.stderr and "stroke" in faulty.stderr, faulty.stderr
    ids = [line.split("(test id ")[1].rstrip(")") for r in (first, faulty) for line in r.stdout.splitlines()
           if "(test id " in line]
    assert len(ids) == 2 and ids[0] != ids[1] and all(i.startswith("sine-") for i in ids), ids


def test_echo_of_a_stream_gets_every_block(own_rig: Rig) -> None:
    """Main: the echo's depth-1 reader lost blocks (76 of 101 during a 2x replay)."""
    rig = own_rig
    echo = subprocess.Popen([sys.executable, "-m", "rig_sim.ctl", "echo", "/rig/actuator_state", "--count", "40",
                             "--timeout", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=rig.env)
    try:
        started = ctl(rig, "start", SINE, "--set", "duration=3.0", "--set", "start_delay=0.0", "--timeout", "60")
        assert started.returncode == 0, started.stderr
        out, err = echo.communicate(timeout=120)
    finally:
        echo.kill()
    lines = [ln for ln in out.splitlines() if ln.startswith("/rig/actuator_state")]
    firsts = [int(ln.split("'first_index': ")[1].split(",")[0]) for ln in lines]
    assert len(lines) == 40 and "not received" not in err, (len(lines), err)
    assert firsts == list(range(firsts[0], firsts[0] + 40 * 50, 50)), firsts


def test_progress_lines_stop_at_stop(rig: Rig) -> None:
    """'90 % (3.5 of 10 s)' was logged after ctl stop (the ramp-down's shorter track)."""
    mark = rig.mark()
    started = ctl(rig, "start", SINE, "--set", "duration=10", "--set", "start_delay=0", "--timeout", "60")
    assert started.returncode == 0, started.stderr
    deadline = time.monotonic() + 60.0
    while "10 % (" not in rig.since(mark) and time.monotonic() < deadline:  # the test is under way
        time.sleep(0.05)
    assert ctl(rig, "stop", "--timeout", "60").returncode == 0
    deadline = time.monotonic() + 60.0
    while "ended: stopped" not in rig.since(mark) and time.monotonic() < deadline:
        time.sleep(0.05)
    text = rig.since(mark)
    after = text[text.index("stop requested"):]
    assert "ended: stopped" in after and " % (" not in after, after
