"""Pre-flight check (rig_sim.rig.preflight): the posts' peaks against the rig's limits before anything moves.

Checked against what the rig really does: the posts' measured motion of the rig's own ActuatorBank (the
servo recursion, sample by sample) and the fault time of the engine's run of the same test.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig import preflight as PF
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import apply_overrides, load_test
from rig_sim.rig.profiles import command_track

TESTS = config_dir() / "tests"
BIG = sys.float_info.max


def _spec(name: str, *sets: str):
    return apply_overrides(load_test(TESTS / name), list(sets))


@pytest.mark.parametrize(("name", "sets"), [("sine.yaml", ["amplitude=0.05"]), ("iso_road.yaml", ["duration=4"]),
                                            ("step.yaml", [])])
def test_servo_response_is_the_rig_banks_response(name: str, sets: list[str]) -> None:
    spec = _spec(name, *sets)
    track = command_track(spec, load_vehicle())
    servo = ServoParams.from_rig(spec.rig(), spec.sample_period)
    bank = ActuatorBank(ActuatorLimits(BIG, BIG, BIG), servo).step_block(track.displacement)
    y, v, a = PF.servo_response(track.displacement, servo)
    for mine, rig in ((y, bank.displacement), (v, bank.velocity), (a, bank.acceleration)):
        assert np.max(np.abs(mine - rig)) <= 1e-9 * np.max(np.abs(rig))


def test_servo_response_from_a_first_command_away_from_rest() -> None:
    servo = ServoParams()
    u = np.full((4, 400), 0.01)
    u[:, 150:] = -0.02
    bank = ActuatorBank(ActuatorLimits(BIG, BIG, BIG), servo).step_block(u)
    y, v, _ = PF.servo_response(u, servo)
    assert y[0, 0] == 0.0 and np.max(np.abs(y - bank.displacement)) < 1e-12
    assert np.max(np.abs(v - bank.velocity)) < 1e-9



@pytest.mark.parametrize(("bandwidth", "damping"), [(15.0, 0.7), (0.1, 1.0), (400.0, 0.3), (50.0, 0.05)])
def test_servo_response_carries_the_state_across_its_chunks(monkeypatch, bandwidth: float, damping: float) -> None:
    """The scan runs chunk by chunk on a long test: with chunks of 64 samples a 3000-sample random walk must give
    the bank's per-sample recursion (slow and fast, over- and under-damped servos) to rounding."""
    servo = ServoParams(bandwidth, damping, 1e-3, "servo")
    u = np.cumsum(np.random.default_rng(7).normal(size=(4, 3000)), axis=1) * 1e-4
    bank = ActuatorBank(ActuatorLimits(BIG, BIG, BIG), servo).step_block(u)
    monkeypatch.setattr(PF, "CHUNK", 64)
    for mine, rig in zip(PF.servo_response(u, servo), (bank.displacement, bank.velocity, bank.acceleration)):
        assert np.max(np.abs(mine - rig)) <= 1e-12 * np.max(np.abs(rig))

def test_a_breach_is_refused_with_post_limit_peak_and_the_time_the_rig_faults() -> None:
    spec = _spec("sine.yaml", "amplitude=0.5")  # 0.5 m on a 0.1 m stroke
    with pytest.raises(PF.PreflightError) as info:
        PF.require(spec, load_vehicle())
    msg = str(info.value)
    first = info.value.result.first_breach
    assert (first.post, first.quantity, first.limit) == ("FL", "stroke", 0.1)
    assert first.peak == pytest.approx(0.5, rel=0.01)
    result = run_test(spec, load_vehicle(None))  # what the rig does: a fault at the predicted sample
    assert result.status == "fault" and result.fault.limit == "stroke" and result.fault.post == "FL"
    assert first.t_first_breach == pytest.approx(result.fault.t, abs=1e-12)
    assert "\n" not in msg and "post FL: stroke peak 0.5 m" in msg and "limit 0.1 m" in msg
    assert f"first at t={result.fault.t:.3f} s" in msg and PF.OPT_IN_FLAG in msg


def test_the_measured_acceleration_through_the_servo_is_checked_not_the_command() -> None:
    # class D at 20 m/s: the rough road's commanded acceleration peaks at ~2000 m/s^2, the 30 Hz servo filters it
    # to ~220 m/s^2 (README example); the rig limits the measured value, so that is the one checked
    spec = _spec("iso_road.yaml", "road_class=D")
    track = command_track(spec, load_vehicle())
    pf = PF.check(spec, load_vehicle())
    assert not pf.ok and pf.first_breach.quantity == "acceleration"
    assert pf.first_breach.peak == pytest.approx(220.0, rel=0.02)
    assert pf.first_breach.peak < 0.5 * np.max(np.abs(track.acceleration))
    result = run_test(spec, load_vehicle(None))
    assert result.fault is not None and pf.first_breach.t_first_breach == pytest.approx(result.fault.t, abs=1e-12)
    assert PF.check(_spec("iso_road.yaml", "road_class=D", "speed=10"), load_vehicle()).ok  # the README's 18 % margin


def test_within_limits_passes_and_states_nothing() -> None:
    said: list[str] = []
    pf = PF.gate(_spec("step.yaml"), 2.63, False, said.append)
    assert pf.ok and said == [] and len(pf.peaks) == 12
    assert all(0 < p.margin < 1 for p in pf.peaks if p.quantity == "stroke")


def test_opt_in_runs_and_states_the_breach() -> None:
    said: list[str] = []
    pf = PF.gate(_spec("sine.yaml", "amplitude=0.5"), 2.63, True, said.append)
    assert not pf.ok and len(said) == 1 and "running into the limit" in said[0] and "post FL" in said[0]


def test_ideal_posts_check_the_command_itself() -> None:
    spec = _spec("sine.yaml", "amplitude=0.05", "actuator=ideal")
    pf = PF.check(spec, load_vehicle())
    track = command_track(spec, load_vehicle())
    vel = next(p for p in pf.peaks if p.post == "FL" and p.quantity == "velocity")
    assert vel.peak == np.max(np.abs(track.velocity[0]))


@pytest.mark.parametrize(("entry", "fault_code", "written"),
                         [("batch", 1, "metadata.yaml"), ("cli run", 3, "sine.csv")])
def test_entry_point_refuses_then_runs_with_the_opt_in(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       entry: str, fault_code: int, written: str) -> None:
    """In this process (each entry point's own process: test_cli_errors, test_readme_commands)."""
    from rig_sim.apps.batch import main as batch_main
    from rig_sim.apps.cli import main as cli_main

    main, argv = {"batch": (batch_main, []), "cli run": (cli_main, ["run"])}[entry]
    argv = [*argv, "--test", str(TESTS / "sine.yaml"), "--set", "amplitude=0.5", "--no-summary", "-o",
            str(tmp_path / "b")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "pre-flight: post FL: stroke" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "b").exists()  # nothing written: refused before the run
    assert main([*argv, PF.OPT_IN_FLAG]) == fault_code
    assert "running into the limit on purpose" in capsys.readouterr().err  # the test's fault
    assert (tmp_path / "b" / written).exists()


def test_campaign_checks_every_road_before_any_run(tmp_path: Path) -> None:
    from analysis.campaign import CampaignError, load_campaign, run_campaign

    text = (config_dir() / "campaigns" / "paper_table3.yaml").read_text()
    (tmp_path / "h.yaml").write_text(text.replace("road_class: C ", "road_class: H "))
    c = load_campaign(tmp_path / "h.yaml", 2, None, 2)
    with pytest.raises(CampaignError, match=r"road 0: pre-flight: post FL: stroke peak .* exceeds the limit 0.1 m"):
        run_campaign(c, tmp_path / "out", workers=0, progress=False)
    assert not (tmp_path / "out").exists()
    default = load_campaign(config_dir() / "campaigns" / "paper_table3.yaml", 2, None, None)
    from analysis.campaign.run import preflight_roads

    said: list[str] = []
    preflight_roads(default, False, said.append)  # the paper's class C roads are within the limits
    assert said == []
