"""Simulator: causal stepping, block-split invariance (bit for bit), corner mode, blow-up, sensors, run_test."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.engine import CHANNELS, SensorModel, Simulator, run_test
from rig_sim.engine.integrator import integrate
from rig_sim.errors import SimulationError
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track

VEHICLE = load_vehicle()


def _road(n=1500, seed=0):
    tr = command_track(TestSpec(profile="iso_psd", duration=(n - 1) * 0.001, start_delay=0.0, seed=seed,
                                parameters_yaml="taper: 0.2"), VEHICLE)
    return tr.t, tr.displacement


def _split(sim, t, zr, sizes):
    sim.reset()
    out, i = [], 0
    for n in sizes:
        out.append(sim.step_block(t[i:i + n], zr[:, i:i + n]))
        i += n
    assert i == t.size
    return out


@pytest.mark.parametrize("model", ["full_vehicle", "corner"])
def test_block_split_is_bit_for_bit(model):
    t, zr = _road()
    sim = Simulator(VEHICLE, model=model, dt=0.001)
    whole = _split(sim, t, zr, [t.size])[0]
    for sizes in ([1] * 40 + [1460], [499, 1, 1000], [250] * 6):
        parts = _split(sim, t, zr, sizes)
        np.testing.assert_array_equal(np.concatenate([p["state"] for p in parts], axis=1), whole["state"])
        for c in CHANNELS:
            np.testing.assert_array_equal(np.concatenate([p["channels"][c] for p in parts]), whole["channels"][c])
        for f in ("theta", "camber", "d", "zu"):
            np.testing.assert_array_equal(np.concatenate([p["rl"][f] for p in parts]), whole["rl"][f])
        assert [p["first_index"] for p in parts] == list(np.cumsum([0, *sizes[:-1]]))


def test_stepping_is_rk4_with_linear_input_between_samples():
    t, zr = _road(600)
    sim = Simulator(VEHICLE, model="corner", dt=0.001)
    out = sim.step_block(t, zr)
    corner = MacphersonCorner(VEHICLE.front, VEHICLE.kinematics)
    ref = integrate(corner.derivatives, np.zeros(4), zr[0], 0.001)
    np.testing.assert_array_equal(out["state"], ref)
    # causal: sample k depends on inputs up to k only
    zr2 = zr.copy()
    zr2[:, 400:] += 0.01
    out2 = Simulator(VEHICLE, model="corner", dt=0.001).step_block(t, zr2)
    np.testing.assert_array_equal(out2["state"][:, :400], out["state"][:, :400])
    assert not np.array_equal(out2["state"][:, 400], out["state"][:, 400])


def test_corner_mode_is_a_heave_only_body_on_four_identical_corners():
    t, zr = _road(800)
    zr[1:] = 0.05  # other posts are ignored in corner mode
    out = Simulator(VEHICLE, model="corner", dt=0.001).step_block(t, zr)
    for c in ("fr", "rl", "rr"):
        for f in ("zs", "theta", "camber", "d"):
            np.testing.assert_array_equal(out[c][f], out["fl"][f])
    np.testing.assert_array_equal(out["heave"], out["fl"]["zs"])
    assert np.all(out["pitch"] == 0) and np.all(out["roll"] == 0)
    for ch in CHANNELS[:6]:
        np.testing.assert_array_equal(out["channels"][ch], out["fl"]["zs_ddot"])
    np.testing.assert_array_equal(out["channels"]["acc_hub_fl"], out["fl"]["zu_ddot"])
    np.testing.assert_array_equal(out["channels"]["disp_strut_fr"], out["fl"]["d"])


def test_full_vehicle_pitch_mode_pitches_the_body():
    spec = TestSpec(profile="sine", mode="pitch", frequency=1.5, amplitude=0.005, duration=3.0)
    r = run_test(spec, VEHICLE)
    assert r.status == "finished"
    assert np.abs(r.suspension["pitch"]).max() > 1e-3  # the pitch mode pitches the body
    # front posts up while rear down: front and rear strut displacements have opposite phase
    c = np.corrcoef(r.sensors["acc_strut_fl"][1000:], r.sensors["acc_shock_rl"][1000:])[0, 1]
    assert c < 0


def test_blow_up_raises_with_time_and_state():
    """A tyre of 1e10 N/m on the ~24 kg wheel (omega * dt ~ 20 at 1 ms, beyond RK4's stability limit 2.8) from a
    1 mm offset: a real numerical blow-up, reported with time and state, nothing non-finite returned."""
    sim = Simulator(VEHICLE, model="corner", corner_params=VEHICLE.front.replace(kt=1e10))
    sim.reset(np.array([1e-3, 0.0, 0.0, 0.0]))
    with pytest.raises(SimulationError, match=r"blew up at t=.* s \(sample \d+\): state"):
        sim.step_block(np.arange(2000) * 1e-3, np.zeros((4, 2000)))


def test_sensor_model_noise_bias_lowpass_and_block_invariance():
    n = 20000
    ch = {c: np.zeros(n) for c in CHANNELS}
    ch["acc_cg"] = np.sin(2 * np.pi * 200.0 * np.arange(n) * 1e-3)
    off = SensorModel()
    assert not off.enabled and np.array_equal(off.process(ch)["acc_cg"], ch["acc_cg"])
    sm = SensorModel(noise_acc=0.05, noise_disp=1e-4, bias_acc=0.2, seed=3)
    out = sm.process(ch)
    assert out["acc_seat"].mean() == pytest.approx(0.2, abs=0.003)
    assert out["acc_seat"].std() == pytest.approx(0.05, rel=0.03)
    assert out["disp_strut_fl"].std() == pytest.approx(1e-4, rel=0.03)
    assert abs(np.corrcoef(out["acc_seat"], out["acc_strut_fl"])[0, 1]) < 0.05  # independent channels
    lp = SensorModel(lowpass=50.0, order=2, noise_acc=0.01, seed=1)
    whole = lp.process(ch)
    steady = whole["acc_cg"][2000:]
    # 2nd-order Butterworth at 50 Hz: gain at 200 Hz about (50/200)^2 = 1/16 (bilinear: a bit less)
    assert 0.02 < (steady.max() - steady.min()) / 2 < 0.08
    lp.reset()
    parts = [lp.process({c: v[i:i + m] for c, v in ch.items()}) for i, m in ((0, 7), (7, 9993), (10000, 10000))]
    for c in CHANNELS:
        np.testing.assert_array_equal(np.concatenate([p[c] for p in parts]), whole[c])


def test_run_test_is_the_node_chain_and_block_size_free():
    spec = TestSpec(profile="iso_shaping", duration=1.5, seed=4, parameters_yaml="sensor_noise_acc: 0.02")
    a = run_test(spec, VEHICLE, block_size=1000)
    b = run_test(spec, VEHICLE, block_size=37)
    assert a.status == b.status == "finished" and a.n == spec.n_samples
    np.testing.assert_array_equal(a.state, b.state)
    for c in CHANNELS:
        np.testing.assert_array_equal(a.sensors[c], b.sensors[c])
    np.testing.assert_array_equal(a.actuator["displacement"], b.actuator["displacement"])
    assert set(a.actuator) >= {"command_displacement", "displacement", "flags"}
    assert set(a.suspension["fl"]) >= {"zs", "theta", "camber", "caster", "kingpin", "geometry_model"}


def test_run_test_stops_at_an_actuator_fault():
    # 8 Hz, 20 mm: peak post velocity 2 pi 8 0.02 = 1.0 m/s > the 0.5 m/s limit set here
    spec = TestSpec(profile="sine", frequency=8.0, amplitude=0.02, duration=3.0, parameters_yaml="velocity_limit: 0.5")
    r = run_test(spec, VEHICLE)
    assert r.status == "fault" and r.fault.post == "FL" and r.fault.limit == "velocity"
    assert r.n == r.fault.index + 1 and r.reason == r.fault.reason
    assert r.actuator["flags"][0, -1] & 128
    assert np.all(np.isfinite(r.state))


def test_samples_must_be_consecutive_on_the_grid():
    from rig_sim.errors import ParameterError

    sim = Simulator(VEHICLE, model="corner", dt=0.001)
    sim.step_block(np.arange(10) * 1e-3, np.zeros((4, 10)))
    with pytest.raises(ParameterError, match="consecutive samples"):
        sim.step_block(np.arange(12, 20) * 1e-3, np.zeros((4, 8)))  # skipped samples 10, 11
