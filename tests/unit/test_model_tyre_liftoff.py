"""The optional unilateral tyre (``tyre: unilateral``) of the 2-DOF corner and the full vehicle: the compiled
equations against a plain transcription (the tyre force change bounded below by minus the static load), the
linear tyre unchanged, the YAML switch and its one-line errors."""

import math

import numpy as np
import pytest

from rig_sim.engine.run import run_batch, run_test
from rig_sim.errors import ParameterError
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.params import STANDARD_GRAVITY, CornerParams, load_vehicle, vehicle_from_dict
from rig_sim.rig.description import TestSpec

VEH = load_vehicle()


def plain_corner(p: CornerParams, x, zr: float) -> np.ndarray:
    """xdot of the corner (docs/model.md) with F = max(-kt Z, -(ms + mu) g): Q1 = mu C sin(b) th'^2 + F,
    Q2 = -ks (l - l0) l' - cs l'^2 th' + C cos(b) F, M(theta) q'' = Q solved as it stands."""
    zs, zsd, th, thd = (float(v) for v in x)
    A, B, C, ph = float(p.A), float(p.B), float(p.C), float(p.alpha) + float(p.theta0)
    beta = th - float(p.theta0)

    def strut(t: float) -> tuple[float, float]:
        length = math.sqrt(A * A + B * B - 2 * A * B * math.cos(ph - t))
        return length, -A * B * math.sin(ph - t) / length

    (l_, dl), (l0, _) = strut(th), strut(0.0)
    Z = zs + C * (math.sin(beta) + math.sin(float(p.theta0))) - zr
    F = max(-float(p.kt) * Z, -(float(p.ms) + float(p.mu)) * STANDARD_GRAVITY)
    q1 = float(p.mu) * C * math.sin(beta) * thd**2 + F
    q2 = -float(p.ks) * (l_ - l0) * dl - float(p.cs) * dl**2 * thd + C * math.cos(beta) * F
    M = np.array([[float(p.ms) + float(p.mu), float(p.mu) * C * math.cos(beta)],
                  [float(p.mu) * C * math.cos(beta), float(p.mu) * C**2]])
    zsdd, thdd = np.linalg.solve(M, [q1, q2])
    return np.array([zsd, zsdd, thd, thdd])


def test_unilateral_corner_equals_the_plain_transcription_on_and_off_the_pad() -> None:
    p = VEH.front.replace(tyre="unilateral")
    corner = MacphersonCorner(p, VEH.kinematics)
    rng = np.random.default_rng(3)
    static_defl = (float(p.ms) + float(p.mu)) * STANDARD_GRAVITY / float(p.kt)  # 16 mm
    off = 0
    for _ in range(200):
        x = rng.normal(0.0, [0.02, 0.3, 0.08, 2.0])
        zr = float(rng.normal(0.0, 0.02))
        got = corner.derivatives(x, zr)
        want = plain_corner(p, x, zr)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
        Z = corner.outputs(x, zr)["zu"] - zr
        off += Z > static_defl
        if Z > static_defl:  # off the pad: the tyre carries nothing, its force change is minus the static load
            assert corner.outputs(x, zr)["tyre_force"] == pytest.approx(-static_defl * float(p.kt), rel=1e-12)
    assert 10 < off < 190  # both sides of lift-off were tried


def test_linear_and_unilateral_agree_bit_for_bit_while_the_wheel_stays_on() -> None:
    spec = TestSpec(profile="step", model="corner", duration=1.5)
    lin = run_test(spec, VEH)
    uni = run_test(spec, VEH.replace(front=VEH.front.replace(tyre="unilateral")))
    for ch in ("zs", "theta", "zs_ddot", "d"):
        np.testing.assert_array_equal(lin.suspension["fl"][ch], uni.suspension["fl"][ch])


def test_a_post_drop_lifts_the_unilateral_wheel_and_the_linear_tyre_pulls() -> None:
    """A 60 mm drop of an ideal post in 10 ms: the unilateral tyre's load (static + change) never goes below 0
    and is 0 for a while; the linear one pulls the wheel down (load < 0)."""
    spec = TestSpec(profile="step", amplitude=-0.06, model="corner", duration=1.0, start_delay=0.2,
                    parameters_yaml="actuator: ideal\nacceleration_limit: 10000.0\nvelocity_limit: 10.0\n")
    static = (float(VEH.front.ms) + float(VEH.front.mu)) * STANDARD_GRAVITY
    lin, uni = (static + run_batch(spec, [p], VEH, channels=["tyre_force"]).outputs["tyre_force"][0]
                for p in (VEH.front, VEH.front.replace(tyre="unilateral")))
    assert lin.min() < -500.0
    assert uni.min() >= -1e-9 and np.sum(uni <= 1e-9) > 5


def test_full_vehicle_unilateral_tyres_carry_nothing_off_the_pad() -> None:
    """Posts FL and RL 50 mm down (about 3x the static deflections): those tyres' load change is minus their
    static load, the vehicle's weight shared by the CG (the axle's mean: one parameter set per axle)."""
    v = VEH.replace(front=VEH.front.replace(tyre="unilateral"), rear=VEH.rear.replace(tyre="unilateral"))
    out = FullVehicle(v).outputs(np.zeros(14), np.array([-0.05, 0.0, -0.05, 0.0]))
    loads = v.static_tyre_loads()
    assert sum(loads.values()) == pytest.approx(v.mass * v.gravity, rel=1e-12)
    assert loads["FL"] > loads["FR"] and loads["FL"] + loads["FR"] > loads["RL"] + loads["RR"]  # CG left, forward
    for corner, axle in (("FL", ("FL", "FR")), ("RL", ("RL", "RR"))):
        bound = -0.5 * (loads[axle[0]] + loads[axle[1]])
        assert out["corners"][corner]["tyre_force"] == pytest.approx(bound, rel=1e-12), corner
    assert out["corners"]["RR"]["tyre_force"] == 0.0
    lin = FullVehicle(VEH).outputs(np.zeros(14), np.array([-0.05, 0.0, -0.05, 0.0]))
    assert lin["corners"]["RL"]["tyre_force"] == pytest.approx(-VEH.rear.kt * 0.05, rel=1e-12)


def test_yaml_switch_and_one_line_errors() -> None:
    from rig_sim.errors import read_yaml_file
    from rig_sim.model.params import default_vehicle_path

    data = read_yaml_file(default_vehicle_path(), "vehicle file")
    data["front"]["tyre"] = {"value": "unilateral", "unit": "-", "source": "test"}
    assert vehicle_from_dict(data).front.tyre == "unilateral"
    data["front"]["tyre"] = {"value": "bouncy", "unit": "-", "source": "test"}
    with pytest.raises(ParameterError) as info:
        vehicle_from_dict(data)
    assert "front.tyre" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ParameterError, match="tyre"):
        CornerParams.stack([VEH.front, VEH.front.replace(tyre="unilateral")])
    with pytest.raises(ParameterError, match="tyre"):
        VEH.front.replace(tyre="solid")


# ---------------------------------------------------------------------------------------------------------------------
# lift-off in the product: the summary's contact loss from the bag, the suspension node's warning

IDEAL = "actuator: ideal\nacceleration_limit: 10000.0\nvelocity_limit: 10.0\n"


@pytest.fixture(scope="module")
def class_e_run(tmp_path_factory: pytest.TempPathFactory):
    """A class E road (Eq 29, 20 m/s, 2 s, ideal posts) under the full vehicle with unilateral tyres, and its bag."""
    from rig_sim.recording import write_run_bag

    v = VEH.replace(front=VEH.front.replace(tyre="unilateral"), rear=VEH.rear.replace(tyre="unilateral"))
    spec = TestSpec(profile="iso_shaping", road_class="E", speed=20.0, duration=2.0, seed=2, parameters_yaml=IDEAL)
    result = run_test(spec, v)
    assert result.status == "finished"
    return v, result, write_run_bag(result, tmp_path_factory.mktemp("class_e") / "bag", start_ns=1_700_000_000 * 10**9)


def _decoded(bag, topic: str, get) -> np.ndarray:
    """One array field of every block message, decoded by mcap_ros2 (not the project's reader)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(next(bag.glob("*.mcap")), "rb") as fh:
        msgs = make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages([topic])
        return np.concatenate([np.asarray(get(m), dtype=float) for _s, _c, _m, m in msgs])


def _runs_off(off: list[bool]) -> tuple[int, int, int]:
    """(samples off, longest run, first index off) by a plain loop."""
    total = longest = run = 0
    first = -1
    for k, o in enumerate(off):
        run = run + 1 if o else 0
        total += o
        longest = max(longest, run)
        if o and first < 0:
            first = k
    return total, longest, first


def test_summary_contact_loss_equals_an_independent_computation_from_the_bag(class_e_run) -> None:
    """Share of time and longest interval off the pad per tyre: analysis.summary against the bag decoded by
    mcap_ros2 and a plain loop, with the static loads from the vehicle file's numbers (axle mean of the CG share);
    the samples off the pad are exactly those where the model's own tyre force sat at its bound."""
    from analysis.summary import summarize
    from rig_sim.model.full_vehicle import FullVehicle

    v, result, bag = class_e_run
    s = summarize(bag, vehicle=v)
    rows = {r["corner"]: r for r in s.tyre}
    assert list(rows) == ["FL", "FR", "RL", "RR"]
    weight, rear = v.mass * v.gravity, v.cg_x / v.wheelbase
    model_force = FullVehicle(v).outputs(result.state, result.actuator["displacement"])["tyre_forces"]
    for i, c in enumerate(("fl", "fr", "rl", "rr")):
        post = _decoded(bag, "/rig/actuator_state", lambda m, c=c: getattr(m, c).displacement)
        wheel = _decoded(bag, "/suspension/state", lambda m, c=c: getattr(m, c).zu)
        kt = float((v.front if c[0] == "f" else v.rear).kt)
        lift = weight * (rear if c[0] == "r" else 1.0 - rear) / 2.0  # the axle's mean: cg_y cancels
        off = [kt * (p - w) <= -lift for p, w in zip(post.tolist(), wheel.tolist(), strict=True)]
        total, longest, _ = _runs_off(off)
        r = rows[c.upper()]
        assert r["liftoff_n"] == pytest.approx(lift, rel=1e-12)
        assert r["off_pad_share"] == pytest.approx(total / len(off), abs=1e-12)
        assert r["off_pad_longest_s"] == pytest.approx(longest * 1e-3, rel=1e-9)
        assert 0.0 < r["off_pad_share"] < 0.3  # it happens, and the wheel is on its pad most of the time
        np.testing.assert_array_equal(np.array(off), model_force[i] <= -lift * (1 - 1e-12))
    # physics: the rear tyres carry less static load (CG ahead of mid-wheelbase), so they leave their pads more
    assert rows["RL"]["off_pad_share"] > rows["FL"]["off_pad_share"]
    assert rows["RR"]["off_pad_share"] > rows["FR"]["off_pad_share"]
    from analysis.summary.text import text_report

    assert "off its pad" in text_report(s)


def test_contact_loss_counts_runs() -> None:
    from analysis.summary.tyre import contact_loss

    assert contact_loss(np.array([0, 1, 1, 0, 1, 1, 1, 0], dtype=bool), 0.01) == (0.625, pytest.approx(0.03))
    assert contact_loss(np.ones(4, dtype=bool), 0.5) == (1.0, 2.0)
    assert contact_loss(np.zeros(3, dtype=bool), 0.5) == (0.0, 0.0)
    assert contact_loss(np.zeros(0, dtype=bool), 0.5) == (0.0, 0.0)


def test_suspension_node_warns_once_per_tyre_at_its_first_lift_off(class_e_run) -> None:
    """The node's LiftoffWatch fed the run block by block (50 samples): one report per tyre, at the first sample
    off the pad (the plain loop over the recorded post and wheel), none for the model's copies of the corner."""
    from rig_sim.nodes.suspension_node import LiftoffWatch

    v, result, _ = class_e_run
    watch = LiftoffWatch(v, "full_vehicle")
    zr = result.actuator["displacement"]
    hits = []
    for a in range(0, result.t.size, 50):
        sl = slice(a, a + 50)
        block = {c: {"zu": result.suspension[c]["zu"][sl]} for c in ("fl", "fr", "rl", "rr")}
        hits += watch.check(result.t[sl], zr[:, sl], block)
    assert sorted(h[0] for h in hits) == ["FL", "FR", "RL", "RR"]  # each tyre once
    lifts = v.liftoff_loads()
    for corner, t, force, load, tyre in hits:
        i = ("FL", "FR", "RL", "RR").index(corner)
        kt = float((v.front if corner[0] == "F" else v.rear).kt)
        off = kt * (zr[i] - result.suspension[corner.lower()]["zu"]) <= -lifts[corner]
        first = _runs_off(off.tolist())[2]
        assert t == pytest.approx(result.t[first]) and force <= -load and load == lifts[corner] and tyre == "unilateral"
    assert not watch.rows  # every tyre reported: nothing watched any more
    assert [h[0] for h in LiftoffWatch(v, "corner").check(result.t[:50], np.full((4, 50), -1.0), block)] == ["FL"]


def test_liftoff_loads_are_the_model_bounds() -> None:
    """What each model's tyre can lose: the full vehicle's axle means of the static loads (their sum the weight),
    the corner's (ms + mu) g at FL; the compiled bound is minus these; an unknown model is a one-line error."""
    loads = VEH.liftoff_loads()
    assert sum(loads.values()) == pytest.approx(VEH.mass * VEH.gravity, rel=1e-12)
    assert loads["FL"] == loads["FR"] > loads["RL"] == loads["RR"]
    corner = VEH.liftoff_loads("corner")
    assert list(corner) == ["FL"] and -corner["FL"] == VEH.front.replace(tyre="unilateral").tyre_min_force
    with pytest.raises(ParameterError) as info:
        VEH.liftoff_loads("bicycle")
    assert "model" in str(info.value) and "\n" not in str(info.value)
