"""Trust in the live chain, the parts that need no DDS: ramp-down, --help of every executable,
the README's class D example, the signal flag and the guarded callbacks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
LIB = ROOT / "install" / "rig_sim" / "lib" / "rig_sim"


# ------------------------------------------------------------------------------------------ ramp-down
def test_ramp_down_reaches_zero_within_half_the_limits() -> None:
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
    from rig_sim.rig.description import TestSpec
    from rig_sim.rig.profiles import command_track, ramp_down

    spec = TestSpec(profile="sine", mode="pitch", amplitude=0.03, frequency=1.0, duration=20.0, start_delay=0.0)
    rig = spec.rig()
    track = command_track(spec, load_vehicle())
    i = 5250  # a quarter period past 5 s: the posts at +-0.03 m (the sine's peak)
    ramped = ramp_down(track, i, rig, spec.sample_period)
    assert ramped is not track and track.n == spec.n_samples, "the input track must not be modified"
    np.testing.assert_array_equal(ramped.displacement[:, :i], track.displacement[:, :i])
    assert ramped.n < track.n, "the rest of the test is replaced, not appended"
    x0 = track.displacement[:, i - 1]
    assert np.max(np.abs(x0)) > 0.029
    np.testing.assert_allclose(ramped.displacement[:, i], x0, atol=1e-15)  # starts where the command was
    np.testing.assert_array_equal(ramped.displacement[:, -1], 0.0)  # ends at 0 and holds it
    assert np.max(np.abs(ramped.velocity[:, i:])) <= 0.5 * rig.velocity_limit * (1 + 1e-9)
    assert np.max(np.abs(ramped.acceleration[:, i:])) <= 0.5 * rig.acceleration_limit * (1 + 1e-9)
    # the velocity is the derivative of the displacement (a consistent command for the servo)
    v_num = np.gradient(ramped.displacement[:, i:], spec.sample_period, axis=1)
    np.testing.assert_allclose(v_num[:, 2:-2], ramped.velocity[:, i + 2:-2], atol=3e-3)  # O(dt^2 jerk)
    # through the servo and the limits: no fault, and the measured posts settle at 0
    bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period))
    blk = bank.step_block(ramped.displacement, ramped.velocity, ramped.acceleration)
    assert blk.fault is None and blk.count == ramped.n
    assert np.max(np.abs(blk.displacement[:, -1])) < 1e-4
    # at the end or beyond: nothing to ramp
    assert ramp_down(track, track.n, rig, spec.sample_period) is track
    with pytest.raises(ValueError, match="index"):
        ramp_down(track, track.n + 1, rig, spec.sample_period)


def test_readme_class_d_example_runs_without_a_limit_fault() -> None:
    """The README's offline example: class D at 10 m/s finishes, at 20 m/s it faults."""
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig.description import apply_overrides, load_test

    readme = (ROOT / "README.md").read_text()
    line = next(x for x in readme.splitlines() if "iso_road.yaml" in x and "road_class=D" in x)
    sets = [part.split()[0] for part in line.split("--set ")[1:]]
    spec = apply_overrides(load_test(ROOT / "config" / "tests" / "iso_road.yaml"), sets)
    assert spec.road_class == "D"
    result = run_test(spec, load_vehicle())
    assert result.fault is None, f"README example faults: {result.fault.reason}"
    fast = apply_overrides(spec, ["speed=20"])
    assert run_test(fast, load_vehicle()).fault is not None, "the 20 m/s case no longer faults: update the README"


# ------------------------------------------------------------------------------------------ --help
EXECUTABLES = ("rig", "suspension", "recorder", "player", "session", "batch")


@pytest.mark.parametrize("name", EXECUTABLES)
def test_help_prints_parameters_and_starts_nothing(name: str, tmp_path: Path) -> None:
    exe = LIB / name
    if not exe.exists():
        pytest.skip("colcon install missing (make setup)")
    env = {**os.environ, "ROS_DOMAIN_ID": "101", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.run([str(exe), "--help"], cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "usage:" in out and "Traceback" not in out + proc.stderr
    assert list(tmp_path.iterdir()) == [], f"--help created {list(tmp_path.iterdir())}"  # no bag, no logs
    if name in ("rig", "suspension", "recorder", "player"):
        assert "parameters (-p NAME:=VALUE)" in out and "exit codes:" in out
        assert "default" in out and "allowed" in out
    if name == "rig":
        # the range of a core field is the core's own (TestSpec's FieldSpec), not a second copy in the node
        assert "duration" in out and "test duration, start delay included [s]; default 5.0; allowed a finite number " \
                                     "> 0 s" in out
        assert "on_consumer_lost" in out and "one of abort, continue" in out
    if name == "recorder":
        assert "flush_interval" in out and "[s]" in out
    if name == "player":
        assert "publish_status" in out and "default false" in out
    if name == "session":
        assert "exit codes:" in out and "--real-time-factor" in out


def test_help_text_lists_every_parameter_with_default_and_range() -> None:
    from rig_sim.nodes.nodeutil import Param, help_text, wants_help

    text = help_text("x", "summary", [Param("speed", 20.0, "speed [m/s]", (0.0, 100.0)),
                                      Param("mode", "a", "mode", ("a", "b")), Param("flag", False, "a flag")])
    assert "speed  speed [m/s]; default 20.0; allowed [0.0, 100.0]" in text
    assert "default 'a'; allowed one of a, b" in text and "default false; allowed true or false" in text
    assert wants_help(["--help"]) and wants_help(["-h", "--ros-args"])
    assert not wants_help(["--ros-args", "-p", "x:=--help"])


# ------------------------------------------------------------------------------------------ signals, guards
def test_signal_only_sets_the_stop_flag() -> None:
    code = ("import os, signal, time\n"
            "from rig_sim.nodes import nodeutil\n"
            "nodeutil.install_signal_handlers()\n"
            "os.kill(os.getpid(), signal.SIGINT); os.kill(os.getpid(), signal.SIGTERM)\n"
            "time.sleep(0.1)\n"
            "print(nodeutil.stop_requested(), nodeutil._Signals.count)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.split() == ["True", "2"], proc.stderr
    assert "KeyboardInterrupt" not in proc.stderr
    code3 = code.replace("signal.SIGTERM)", "signal.SIGTERM); os.kill(os.getpid(), signal.SIGINT)")
    assert subprocess.run([sys.executable, "-c", code3], capture_output=True, timeout=60, cwd=ROOT).returncode == 130
    # importing nodeutil (outside one of our executables) installs nothing; checked in a fresh process, since
    # earlier in-process tests (rclpy init/shutdown) may leave pytest's own handlers changed
    probe = ("import signal\nbefore = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]\n"
             "from rig_sim.nodes import nodeutil  # noqa: F401\n"
             "after = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]\n"
             "print(*[a is b for a, b in zip(before, after)])\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.stdout.split() == ["True", "True"], out.stderr


def test_guarded_callbacks_refuse_instead_of_raising() -> None:
    from rig_sim.nodes.nodeutil import guarded, guarded_service

    logged: list[str] = []
    node = type("N", (), {"get_logger": lambda self: type("L", (), {"error": lambda _s, m: logged.append(m)})()})()

    def bad(msg):
        raise ValueError(f"bad {msg}")

    guarded(node, "/topic", bad)("x")
    assert logged and "/topic" in logged[0] and "bad x" in logged[0]
    resp = guarded_service(node, "start_test", lambda req, resp: bad(req), lambda r, why: (r, why))("req", "resp")
    assert resp[0] == "resp" and "request refused" in resp[1] and "bad req" in resp[1]
