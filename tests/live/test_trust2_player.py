"""Node start-up errors are one line and exit 2: the player's parameters, ROS arguments rclpy
refuses, a bag behind a symlink loop, and an unknown parameter warned with the closest valid name."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

RIG_TOPICS = ["/rig/test", "/rig/status", "/rig/actuator_state"]


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory) -> Path:
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec

    path = tmp_path_factory.mktemp("player") / "bag"
    return write_run_bag(run_test(TestSpec(test_id="p", duration=0.2, start_delay=0.0), load_vehicle()), path, 10**18)


def _run(args: list[str], tmp_path: Path) -> tuple[int, str]:
    proc = subprocess.run([str(rosproc.LIB / "player"), *args], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, env=os.environ.copy())
    return proc.returncode, (proc.stdout + proc.stderr).strip()


@pytest.mark.parametrize(("params", "word"), [
    (["-p", "rate:=-1.0"], "rate"), (["-p", "rate:=1000000.0"], "rate"),
    (["-p", "wait_for_subscribers:=false"], "wait_for_subscribers"), (["-p", "remap:=['garbage']"], "remap"),
    (["-p", "topics:=['/nope']"], "/nope"), (["-p", "bag:=" + "x" * 5000], "at most 4096 characters"),
])
def test_bad_player_parameters(ros_domain, small_bag: Path, tmp_path: Path, params: list[str], word: str) -> None:
    """Main: a traceback for rate -1 / 1e6, wait_for_subscribers:=false and remap:=['garbage']."""
    code, text = _run(["--ros-args", "-p", f"bag:={small_bag}", *params], tmp_path)
    lines = [ln for ln in text.splitlines() if "player" in ln and "error" in ln]
    assert code == 2 and len(lines) == 1 and word in lines[0] and "Traceback" not in text, (code, text)


@pytest.mark.parametrize("case", ["missing params file", "params file not YAML", "empty -p value", "symlink loop"])
def test_bad_arguments_and_paths(ros_domain, tmp_path: Path, case: str) -> None:
    """Main: RCLError from rclpy.init (params file, -p output:=) and OSError (ELOOP) raised tracebacks."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("player: {ros__parameters: [1, 2\n")
    loop = tmp_path / "loop"
    os.symlink(loop, loop)
    args = {"missing params file": ["--ros-args", "--params-file", str(tmp_path / "none.yaml")],
            "params file not YAML": ["--ros-args", "--params-file", str(bad)],
            "empty -p value": ["--ros-args", "-p", "bag:="],
            "symlink loop": ["--ros-args", "-p", f"bag:={loop}"]}[case]
    code, text = _run(args, tmp_path)
    assert code == 2 and "error:" in text and "Traceback" not in text, (code, text)


def test_an_unknown_parameter_is_warned_with_the_closest_name(ros_domain, small_bag: Path, tmp_path: Path) -> None:
    """Item 11: -p amplitdue:=0.01 was ignored without a word (here: the player's 'rat' for 'rate')."""
    code, text = _run(["--ros-args", "-p", f"bag:={small_bag}", "-p", "rat:=0.0", "-p", "wait_for_subscribers:=0"],
                      tmp_path)
    assert code == 0 and "unknown parameter 'rat' ignored; did you mean 'rate'?" in text, (code, text)


def test_a_bag_warning_of_the_player_is_one_line(ros_domain, small_bag: Path, tmp_path: Path) -> None:
    """Item 12: a BagWarning (here: no metadata.yaml, the .mcap file is read) came in Python's two-line format
    with an internal file:line and the source line."""
    import shutil

    bag = tmp_path / "bag"
    shutil.copytree(small_bag, bag)
    (bag / "metadata.yaml").unlink()
    code, text = _run(["--ros-args", "-p", f"bag:={bag}", "-p", "wait_for_subscribers:=0"], tmp_path)
    warned = [ln for ln in text.splitlines() if "no metadata.yaml" in ln]
    assert code == 0 and len(warned) == 1 and warned[0].startswith("player: warning: "), (code, text)
    assert ".py:" not in text and "warnings.warn" not in text, text


def test_a_replayed_status_does_not_reach_a_live_bag(ros_node, tmp_path: Path) -> None:
    """Item 5: a player with publish_status:=true during a live recording put foreign /rig/status rows into the
    live bag while the recorder's log said they were ignored."""
    from analysis.reader import open_bag
    from rig_interfaces.msg import RigStatus
    from rig_interfaces.srv import StopTest
    from rig_sim import topics
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.nodes import qos
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    old = write_run_bag(run_test(TestSpec(test_id="old", duration=0.5, start_delay=0.0), load_vehicle()),
                        tmp_path / "old", 10**18)
    live = tmp_path / "live"
    # the rig's topics only: no suspension runs, and a recorder of its streams would wait for them after the end
    rec = rosproc.start("recorder", {"output": str(live), "stop_on_finish": True, "topics": RIG_TOPICS},
                        log=tmp_path / "recorder.log")
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.005, "duration": 120.0, "start_delay": 0.0,
                                "test_id": "live", "autostart": True, "autostart_wait": 120.0,
                                "consumers": ["recorder"], "exit_on_finish": True}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: any(s.test_id == "live" and s.state_name == "running"
                                                        for s in status), 180.0)
        # every topic of the bag, /rig/status first: the replay starts once the rig, the recorder and this
        # listener subscribe to it (a reader that discovered the player after its last status would get none)
        player = rosproc.start("player", {"bag": str(old), "rate": 0.0, "publish_status": True,
                                          "topics": ["/rig/status", "/rig/test", "/rig/actuator_state",
                                                     "/suspension/sensors", "/suspension/state", "/clock"],
                                          "wait_for_subscribers": 3}, log=tmp_path / "player.log")
        assert rosproc.spin_until(executor, lambda: player.poll() is not None, 120.0)
        assert rosproc.spin_until(executor, lambda: any(s.test_id == "old" for s in status), 10.0)  # it was sent
        rosproc.call(node, executor, StopTest, topics.SERVICE_STOP, StopTest.Request(reason="done"))
        assert rosproc.wait_exit(rec, 120.0) == 0
    finally:
        rosproc.stop_all((rig, rec))
    with open_bag(live) as b:
        ids = {r.msg["test_id"] for r in b.read_messages(["/rig/status"])}
    assert "old" not in ids and "live" in ids, ids
    assert "ignored (not written)" in (tmp_path / "recorder.log").read_text()
