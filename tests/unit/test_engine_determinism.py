"""The compiled batch: a set's result is bit for bit independent of N, order, chunk and threads, and equals the
live chain (``run_test``, any block size) bit for bit -- corner and full vehicle; only the requested channels
are stored; a numerical blow-up raises ``BlowUp`` with time, state and set index as attributes."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from rig_sim.engine import BlowUp, run_batch, run_test
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec

VEHICLE = load_vehicle()
CORNER_SPEC = TestSpec(profile="iso_shaping", model="corner", duration=0.8, seed=3)
FULL_SPEC = TestSpec(profile="iso_shaping", model="full_vehicle", duration=0.8, seed=4)


def _corner_sets(n, seed=0):
    rng = np.random.default_rng(seed)
    f = VEHICLE.front
    return [f.replace(ks=float(f.ks * rng.uniform(0.7, 1.3)), cs=float(f.cs * rng.uniform(0.7, 1.3)),
                      C=float(f.C * rng.uniform(0.9, 1.1)), theta0=float(f.theta0 + rng.uniform(-0.05, 0.05)))
            for _ in range(n)]


def _vehicles(n, seed=0, wheelbases=None):
    rng = np.random.default_rng(seed)
    v = VEHICLE
    out = []
    for i in range(n):
        kw = dict(mass=float(v.mass * rng.uniform(0.9, 1.1)),
                  inertia_roll=float(v.inertia_roll * rng.uniform(0.8, 1.2)),
                  rear=v.rear.replace(cs=float(v.rear.cs * rng.uniform(0.7, 1.3))),
                  front=v.front.replace(ks=float(v.front.ks * rng.uniform(0.7, 1.3))))
        if wheelbases is not None:
            kw["wheelbase"] = wheelbases[i]
        out.append(v.replace(**kw))
    return out


def test_corner_set_is_independent_of_n_order_chunk_and_threads():
    sets = _corner_sets(23, seed=1)
    ref = run_batch(CORNER_SPEC, sets, VEHICLE, chunk=5, threads=1)
    for kw in (dict(chunk=1, threads=2), dict(chunk=256, threads=2), dict(chunk=7, threads=1)):
        other = run_batch(CORNER_SPEC, sets, VEHICLE, **kw)
        for name in ref.outputs:
            np.testing.assert_array_equal(other.outputs[name], ref.outputs[name], err_msg=f"{name} {kw}")
        np.testing.assert_array_equal(other.state, ref.state)
    alone = run_batch(CORNER_SPEC, [sets[17]], VEHICLE, channels=("zs_ddot", "camber", "d"))
    rev = run_batch(CORNER_SPEC, sets[::-1], VEHICLE, channels=("zs_ddot", "camber", "d"), threads=2, chunk=3)
    for name in ("zs_ddot", "camber", "d"):
        np.testing.assert_array_equal(alone.outputs[name][0], ref.outputs[name][17])
        np.testing.assert_array_equal(rev.outputs[name][::-1], ref.outputs[name])


def test_corner_lanes_equal_the_one_set_loop_bit_for_bit():
    """kernel.corner_sets (LANES sets side by side, SIMD) == kernel.simulate_sets (one set after the other), bit
    for bit: every output (angles too) and state, with unused lanes (13 sets) and a set blowing up mid-group
    (its lane runs on, unstored: the sets after it in the group are unaffected)."""
    from rig_sim.engine import kernel
    from rig_sim.engine.run import _corner_vectors, _posts
    from rig_sim.model import corner_eqs as ceq

    sets = _corner_sets(13, seed=5)
    sets[9] = sets[9].replace(kt=2e9)  # unstable at 1 kHz (as in the blow-up test below)
    D = _corner_vectors(sets, VEHICLE)
    t, post, _ = _posts(CORNER_SPEC, VEHICLE)
    U, n, dt = np.ascontiguousarray(post), t.size, CORNER_SPEC.sample_period
    sel = np.arange(ceq.N_OUTPUTS)
    runs = []
    for lanes in (True, False):
        Y, S = np.full((13, sel.size, n), np.nan), np.full((13, 4, n), np.nan)
        fk, fx = np.full(13, -2), np.zeros((13, 4))
        if lanes:
            kernel.corner_sets(D, U, dt, 1e3, sel, True, Y, S, True, 0, 13, fk, fx)
        else:
            kernel.simulate_sets(kernel.MODEL_CORNER, D, U, dt, 1, 1e3, sel, True, Y, S, True, 0, 13, fk, fx)
        runs.append((Y, S, fk, fx))
    fk = runs[0][2]
    assert 0 < fk[9] < n - 1 and np.all(np.delete(fk, 9) == -1)
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("block_size", [1, 37, 1000])
def test_corner_batch_equals_the_live_chain_bit_for_bit(block_size):
    sets = _corner_sets(3, seed=2)
    b = run_batch(CORNER_SPEC, sets, VEHICLE, threads=2, chunk=1)
    for i, p in enumerate(sets):
        r = run_test(CORNER_SPEC, VEHICLE.with_front_overrides(ks=p.ks, cs=p.cs, C=p.C, theta0=p.theta0), block_size)
        for name in ("zs", "theta", "theta_ddot", "zs_ddot", "zu_ddot", "d", "camber", "caster", "kingpin"):
            np.testing.assert_array_equal(b.outputs[name][i], r.suspension["fl"][name], err_msg=name)
        np.testing.assert_array_equal(b.state[:, i, :], r.state)
        np.testing.assert_array_equal(b.post, r.actuator["displacement"])


def test_full_vehicle_batch_equals_the_live_chain_and_is_independent_of_n_and_threads():
    vs = _vehicles(5, seed=3)
    chans = ("acc_cg", "acc_seat", "disp_strut_fl", "acc_hub_fl", "fl.camber", "rl.zu", "pitch", "heave")
    b = run_batch(FULL_SPEC, vehicles=vs, channels=chans, chunk=2, threads=2)
    assert b.state is None and b.model == "full_vehicle" and b.bytes_per_set_sample == 8 * len(chans)
    one = run_batch(FULL_SPEC, vehicles=[vs[3]], channels=chans)
    for c in chans:
        np.testing.assert_array_equal(one.outputs[c][0], b.outputs[c][3])
    for i in (0, 3):
        r = run_test(FULL_SPEC, vs[i], block_size=50)
        for c in ("acc_cg", "acc_seat", "disp_strut_fl", "acc_hub_fl"):
            np.testing.assert_array_equal(b.outputs[c][i], r.sensors[c], err_msg=c)
        np.testing.assert_array_equal(b.outputs["fl.camber"][i], r.suspension["fl"]["camber"])
        np.testing.assert_array_equal(b.outputs["rl.zu"][i], r.suspension["rl"]["zu"])
        np.testing.assert_array_equal(b.outputs["pitch"][i], r.suspension["pitch"])


def test_full_vehicle_sets_of_different_wheelbase_get_their_own_road():
    vs = _vehicles(4, seed=5, wheelbases=[2.5, 2.5, 2.7, 2.7])
    b = run_batch(FULL_SPEC, vehicles=vs, channels=("acc_shock_rl",))
    assert b.posts.shape[0] == 2 and list(b.post_index) == [0, 0, 1, 1]
    for i in (1, 2):
        r = run_test(FULL_SPEC, vs[i])
        np.testing.assert_array_equal(b.outputs["acc_shock_rl"][i], r.sensors["acc_shock_rl"])
    assert not np.array_equal(b.posts[0][2], b.posts[1][2])  # the rear posts lag by wheelbase / speed


def test_channels_memory_and_bad_input():
    sets = _corner_sets(4)
    b = run_batch(CORNER_SPEC, sets, VEHICLE, channels=("zs_ddot", "tyre_force"))
    assert set(b.outputs) == {"zs_ddot", "tyre_force"} and b.state is None
    assert b.bytes_per_set_sample == 16 and b.outputs["zs_ddot"].shape == (4, b.t.size)
    full = run_batch(CORNER_SPEC, sets, VEHICLE)
    assert full.bytes_per_set_sample == 8 * (15 + 4) and full.state.shape == (4, 4, b.t.size)
    with pytest.raises(ParameterError, match="channels"):
        run_batch(CORNER_SPEC, sets, VEHICLE, channels=("acc_cg",))
    with pytest.raises(ParameterError, match="max_bytes"):
        run_batch(CORNER_SPEC, sets, VEHICLE, channels=("zs",), max_bytes=1000)
    with pytest.raises(ParameterError, match="threads"):
        run_batch(CORNER_SPEC, sets, VEHICLE, threads=0)


def test_a_blow_up_names_time_state_and_set_as_attributes():
    sets = _corner_sets(6, seed=7)
    sets[4] = sets[4].replace(kt=2e9)  # 8 kHz wheel hop: RK4 at 1 kHz is unstable
    with pytest.raises(BlowUp) as info:
        run_batch(CORNER_SPEC, sets, VEHICLE, channels=("zs",), threads=2, chunk=2)
    exc = info.value
    assert isinstance(exc, SimulationError)
    assert exc.set_index == 4 and exc.model == "corner"
    assert 0.0 < exc.t <= CORNER_SPEC.duration and exc.sample == round(exc.t / CORNER_SPEC.sample_period)
    assert exc.state.shape == (4,) and not (np.all(np.isfinite(exc.state)) and np.abs(exc.state).max() <= 1e3)
    again = pickle.loads(pickle.dumps(exc))  # crosses process pools with its attributes
    assert (again.set_index, again.t, again.sample) == (exc.set_index, exc.t, exc.sample)
    kept = run_batch(CORNER_SPEC, sets, VEHICLE, channels=("zs",), on_fault="keep")
    assert list(kept.faults) == [4] and kept.faults[4].sample == exc.sample
    assert np.all(kept.outputs["zs"][4, exc.sample:] == 0.0)
    clean = run_batch(CORNER_SPEC, sets[:4], VEHICLE, channels=("zs",))
    np.testing.assert_array_equal(kept.outputs["zs"][:4], clean.outputs["zs"])
