"""The Macpherson twin (rig_sim.multibody.macpherson): hard points match Table 1, the loop holds to 1e-6 m, the
switched-to-2-DOF-assumptions linkage equals the 2-DOF model, bad input gives one-line errors."""

import dataclasses

import numpy as np
import pytest

from rig_sim.engine.run import run_test
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.multibody.hardpoints import check_table1, load_multibody
from rig_sim.multibody.macpherson import Options, macpherson
from rig_sim.multibody.simulate import StrutLimit, simulate
from rig_sim.rig.description import TestSpec

VEH = load_vehicle()
MB = load_multibody(vehicle=VEH)
IDEAL = "actuator: ideal\nacceleration_limit: 10000.0\nvelocity_limit: 10.0\n"
TWO_DOF = Options(tyre="linear", gravity=False, masses="point", tyre_at="q", caster=False, strut="arm_point")


def _moved(point: str, dx: np.ndarray):
    return dataclasses.replace(MB, points=dict(MB.points, **{point: MB.point(point) + dx}))


def test_hard_points_reproduce_table1_and_a_moved_point_is_named() -> None:
    check_table1(MB, VEH.front, VEH.kinematics)  # the file's points: within 1e-6 m / rad
    with pytest.raises(ParameterError) as info:
        check_table1(_moved("w", np.array([0.0, 0.002, 0.0])), VEH.front, VEH.kinematics)
    msg = str(info.value)
    assert "multibody.hard_points.w" in msg and "A = 0.658" in msg and "\n" not in msg


def test_static_equilibrium_holds_and_the_loop_closes_to_1e6() -> None:
    tw = macpherson(MB, VEH.front, VEH.kinematics)
    tr = simulate([tw], np.zeros(500), 0.001)[0]
    assert np.max(np.abs(tr.outputs["zs"])) < 1e-6 and np.max(np.abs(tr.outputs["theta"])) < 1e-5
    assert np.max(tr.outputs["closure_error"]) < 1e-6
    assert tw.tyre_static == pytest.approx(9.81 * (float(VEH.front.ms) + float(VEH.front.mu)), rel=1e-9)


def test_with_the_2dof_assumptions_the_linkage_equals_the_2dof_model() -> None:
    """Every switch at the 2-DOF's assumption: the linkage reproduces run_test's corner on a road to 1e-3; the
    true linkage differs by more than 5 % (the comparison can fail)."""
    spec = TestSpec(profile="iso_shaping", model="corner", duration=1.5, seed=1, parameters_yaml=IDEAL)
    ref = run_test(spec, VEH)
    zr = ref.actuator["displacement"][0]
    same, true = simulate([macpherson(MB, VEH.front, VEH.kinematics, TWO_DOF),
                           macpherson(MB, VEH.front, VEH.kinematics)], zr, 0.001)
    for ch in ("zs", "theta", "d", "v", "zs_ddot"):
        r = ref.suspension["fl"][ch]
        assert np.max(np.abs(same.outputs[ch] - r)) / np.max(np.abs(r)) < 1e-3, ch
    r = ref.suspension["fl"]["v"]
    assert np.max(np.abs(true.outputs["v"] - r)) / np.max(np.abs(r)) > 0.05


def test_strut_bottoming_is_a_one_line_error_naming_the_limit() -> None:
    zr = np.concatenate([np.zeros(10), np.linspace(0.0, 0.25, 200), np.full(300, 0.25)])
    with pytest.raises(StrutLimit) as info:
        simulate([macpherson(MB, VEH.front, VEH.kinematics)], zr, 0.001)
    msg = str(info.value)
    assert "multibody.limits.strut_compression" in msg and "\n" not in msg


def test_hard_points_that_cannot_close_the_loop_are_named() -> None:
    with pytest.raises(ParameterError) as info:
        macpherson(_moved("s", MB.point("w") - MB.point("s") + np.array([0.0, 0.001, 0.0])), VEH.front,
                   VEH.kinematics)
    assert "multibody.hard_points.s" in str(info.value) and "\n" not in str(info.value)


def test_unilateral_tyre_lifts_off_and_the_linear_one_pulls() -> None:
    """A 60 mm post drop in 20 ms: the unilateral tyre's load stays >= 0 and reaches 0 (lift-off); the linear
    tyre's total load goes negative (it pulls the wheel down)."""
    zr = np.concatenate([np.zeros(10), np.linspace(0.0, -0.06, 20), np.full(400, -0.06)])
    uni, lin = simulate([macpherson(MB, VEH.front, VEH.kinematics),
                         macpherson(MB, VEH.front, VEH.kinematics, Options(tyre="linear"))], zr, 0.001)
    assert np.min(uni.outputs["tyre_load"]) >= 0.0 and np.sum(uni.outputs["tyre_load"] == 0.0) > 5
    assert np.min(lin.outputs["tyre_load"]) < -100.0


def test_the_yaml_section_is_checked_key_by_key() -> None:
    from rig_sim.errors import read_yaml_file
    from rig_sim.model.params import default_vehicle_path
    from rig_sim.multibody.hardpoints import multibody_from_dict

    data = read_yaml_file(default_vehicle_path(), "vehicle file")
    del data["multibody"]["hard_points"]["contact"]
    with pytest.raises(ParameterError, match=r"multibody\.hard_points"):
        multibody_from_dict(data)
    data = read_yaml_file(default_vehicle_path(), "vehicle file")
    data["multibody"]["bodies"]["arm"]["mass"]["unit"] = "g"
    with pytest.raises(ParameterError, match=r"multibody\.bodies\.arm\.mass\.unit"):
        multibody_from_dict(data)


def test_a_batch_is_bit_for_bit_the_same_whatever_the_threads_and_its_company() -> None:
    spec = TestSpec(profile="iso_shaping", model="corner", duration=0.8, seed=2, parameters_yaml=IDEAL)
    zr = run_test(spec, VEH).actuator["displacement"][0]
    twins = [macpherson(MB, VEH.front.replace(C=c), VEH.kinematics, rederive=True, check=False)
             for c in (0.30, 0.33, 0.36)]
    one = simulate(twins, zr, 0.001, threads=1)
    two = simulate(twins, zr, 0.001, threads=2)
    alone = simulate(twins[2:], zr, 0.001)[0]
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(alone.outputs["zs_ddot"], one[2].outputs["zs_ddot"])
    assert not np.array_equal(one[0].outputs["d"], one[2].outputs["d"])  # the designs differ


def test_tyre_damping_acts_on_the_velocity_relative_to_the_post() -> None:
    """The linkage with the 2-DOF's assumptions and a tyre damper ct against a plain RK4 of the 2-DOF with the
    damper -ct (zq' - zr') at q (the post's velocity constant over each sample interval): equal to 1e-4; without
    the damper they differ by > 1 %. A damper on a unilateral tyre is refused (one line)."""
    from rig_sim.model.corner import MacphersonCorner

    ct, dt, n = 300.0, 1e-3, 400
    p = VEH.front
    zr = np.concatenate([np.zeros(50), np.linspace(0.0, 0.02, 20), np.full(n - 70, 0.02)])
    corner = MacphersonCorner(p, VEH.kinematics)
    ms, mu, C, th0 = float(p.ms), float(p.mu), float(p.C), float(p.theta0)

    def f(x: np.ndarray, z: float, zd: float) -> np.ndarray:
        cb = np.cos(x[2] - th0)
        force = -ct * (x[1] + C * cb * x[3] - zd)
        acc = np.linalg.solve([[ms + mu, mu * C * cb], [mu * C * cb, mu * C * C]], [force, C * cb * force])
        return corner.derivatives(x, z) + np.array([0.0, acc[0], 0.0, acc[1]])

    x, ref = np.zeros(4), [0.0]
    for k in range(1, n):
        u0, u1 = zr[k - 1], zr[k]
        vel, um = (u1 - u0) / dt, 0.5 * (u0 + u1)
        k1 = f(x, u0, vel)
        k2 = f(x + 0.5 * dt * k1, um, vel)
        k3 = f(x + 0.5 * dt * k2, um, vel)
        k4 = f(x + dt * k3, u1, vel)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        ref.append(x[2])
    ref = np.array(ref)
    damped, bare = simulate([macpherson(MB, p, VEH.kinematics, dataclasses.replace(TWO_DOF, tyre_damping=ct)),
                             macpherson(MB, p, VEH.kinematics, TWO_DOF)], zr, dt)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(damped.outputs["theta"] - ref)) / scale < 1e-4
    assert np.max(np.abs(bare.outputs["theta"] - ref)) / scale > 1e-2
    with pytest.raises(ParameterError, match=r"options\.tyre_damping"):
        macpherson(MB, p, VEH.kinematics, Options(tyre_damping=ct))


def test_the_twin_model_is_its_mjcf_compiled_array_for_array() -> None:
    """The preloads are written into the one compiled model (no second compilation): it must be the model its
    recorded MJCF text compiles to, every numeric array equal, for the true linkage and every switch."""
    import mujoco

    from rig_sim.multibody.compare import SWITCHES

    for opts in (Options(), *SWITCHES.values()):
        tw = macpherson(MB, VEH.front, VEH.kinematics, opts, 0.001, check=False)
        ref = mujoco.MjModel.from_xml_string(tw.xml)
        names = [k for k in dir(ref) if not k.startswith("_") and isinstance(getattr(ref, k, None), np.ndarray)]
        assert len(names) > 100
        for k in names:
            np.testing.assert_array_equal(getattr(tw.model, k), getattr(ref, k), err_msg=f"{opts} {k}")
        assert (tw.info["preload"][0] > 3000.0) == opts.gravity  # the static tyre load is in (~ (ms + mu) g)


def test_the_profiler_clock_off_changes_nothing_but_the_timers() -> None:
    """simulate() runs with MuJoCo's profiler clock off (a quarter of a step's CPU): the same states bit for bit as
    with the bindings' clock on, mjData.timer empty inside the block, and the clock back on after it."""
    import mujoco

    from rig_sim.multibody.mjtimer import profiler_clock_off

    tw = macpherson(MB, VEH.front, VEH.kinematics, Options(), 0.001, check=False)

    def run() -> tuple[np.ndarray, float]:
        d = mujoco.MjData(tw.model)
        out = []
        for k in range(300):
            d.ctrl[0] = 0.2 * np.cos(0.05 * k)  # post velocity [m/s]
            mujoco.mj_step(tw.model, d)
            out.append(np.concatenate([d.qpos, d.qvel, d.act]))
        return np.array(out), float(d.timer[int(mujoco.mjtTimer.mjTIMER_STEP)].duration)

    on, timed_on = run()
    with profiler_clock_off():
        off, timed_off = run()
    again, timed_again = run()
    np.testing.assert_array_equal(on, off)
    np.testing.assert_array_equal(on, again)
    assert timed_off == 0.0 and timed_on > 0.0 and timed_again > 0.0
