"""Node start-up errors are one line and exit 2 (issue 24 items 9-11): the player's parameters, ROS arguments rclpy
refuses, a bag behind a symlink loop, and an unknown parameter warned with the closest valid name."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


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
