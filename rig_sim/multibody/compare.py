"""The 2-DOF corner against the Macpherson twin: the tests, switches and measures of docs/validation.md.

Every comparison drives both models with the same measured post displacement (``run_test`` of the corner gives
the post and the 2-DOF response in one go) and reads the same outputs: zs_ddot (the sprung-mass acceleration,
the paper's acc_zs), theta_ddot, theta, d = zs - zu, v = d_dot (the five Table 4 outputs).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rig_sim.engine.run import RunResult, run_test
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.linear import modes
from rig_sim.model.params import VehicleParams
from rig_sim.multibody.hardpoints import MultibodyParams
from rig_sim.multibody.linearise import twin_modes
from rig_sim.multibody.macpherson import Options, macpherson
from rig_sim.multibody.simulate import Trajectory, simulate
from rig_sim.multibody.sweep import kinematic_curves
from rig_sim.rig.description import TestSpec

#: the five outputs of the paper's Table 4 (2-DOF / twin output names)
TABLE4 = ("zs_ddot", "theta_ddot", "theta", "d", "v")
#: the 2-DOF's assumptions, each switched on in the twin alone (name -> options)
SWITCHES = {
    "strut w-p on the arm": Options(strut="arm_point"),
    "no gravity, no preload": Options(gravity=False, tyre="linear"),
    "links massless, mu at q": Options(masses="point"),
    "tyre force at q": Options(tyre_at="q"),
    "no caster (planar)": Options(caster=False),
}
#: the same switches one after the other: each step's change is its share of the twin - 2-DOF difference, and
#: the last step is the 2-DOF's model exactly
CHAIN = tuple(SWITCHES)


def chain_options() -> dict[str, Options]:
    """Cumulative options along ``CHAIN``: name '+ <switch>' -> the options with it and all before it."""
    out, opts = {}, Options()
    for name in CHAIN:
        sw = SWITCHES[name]
        opts = dataclasses.replace(opts, **{f.name: getattr(sw, f.name) for f in dataclasses.fields(sw)
                                            if getattr(sw, f.name) != getattr(Options(), f.name)})
        out[f"+ {name}"] = opts
    return out


#: ideal posts (the road at the tyre) with the limits the paper campaign lifts (config/campaigns/paper_table3.yaml)
IDEAL_POSTS = "actuator: ideal\nacceleration_limit: 10000.0\nvelocity_limit: 10.0\n"


def road_spec(road_class: str, duration: float, seed: int = 1, speed: float = 20.0) -> TestSpec:
    """The paper's road (Eq 29 shaping filter) at the tyre, corner model, from rest, 1 kHz."""
    return TestSpec(profile="iso_shaping", road_class=road_class, speed=speed, duration=duration, start_delay=0.0,
                    seed=seed, model="corner", parameters_yaml=IDEAL_POSTS)


@dataclass
class Drive:
    """A test's post input and the 2-DOF's response: ``ref`` (run_test), ``zr`` post FL [m], ``dt`` [s]."""

    ref: RunResult
    zr: np.ndarray
    dt: float

    @property
    def two_dof(self) -> dict[str, np.ndarray]:
        """The 2-DOF corner's outputs (run_test's FL corner)."""
        return self.ref.suspension["fl"]


def drive(spec: TestSpec, vehicle: VehicleParams) -> Drive:
    """Run the 2-DOF on ``spec`` and keep its measured post FL as the twins' input."""
    ref = run_test(spec, vehicle)
    return Drive(ref=ref, zr=np.ascontiguousarray(ref.actuator["displacement"][0]), dt=spec.sample_period)


def rms(x: np.ndarray, window: np.ndarray) -> float:
    """RMS of x over the boolean window."""
    return float(np.sqrt(np.mean(np.square(x[window]))))


def rms_rows(dr: Drive, trajs: dict[str, Trajectory], transient: float) -> dict[str, dict[str, float]]:
    """RMS of the Table 4 outputs after ``transient`` [s]: '2-DOF' and each trajectory (name -> output -> value),
    with 'nrmse:<output>' = RMS(twin - 2-DOF) / RMS(2-DOF) for the twins."""
    w = dr.ref.t >= transient
    out = {"2-DOF": {k: rms(dr.two_dof[k], w) for k in TABLE4}}
    for name, tr in trajs.items():
        row = {k: rms(tr.outputs[k], w) for k in TABLE4}
        row.update({f"nrmse:{k}": rms(tr.outputs[k] - dr.two_dof[k], w) / out["2-DOF"][k] for k in TABLE4})
        out[name] = row
    return out


def twins_for(mb: MultibodyParams, vehicle: VehicleParams, dt: float) -> dict:
    """The nominal twin, one twin per switch of ``SWITCHES`` ('only: <switch>') and one per step of the cumulative
    ``CHAIN`` ('+ <switch>'; the last one is the 2-DOF's model): name -> Twin."""
    p, kin = vehicle.front, vehicle.kinematics
    out = {"Macpherson twin": macpherson(mb, p, kin, Options(), dt)}
    out.update({f"only: {name}": macpherson(mb, p, kin, o, dt) for name, o in SWITCHES.items()})
    out.update({name: macpherson(mb, p, kin, o, dt) for name, o in chain_options().items()})
    return out


def modes_rows(twins: dict, vehicle: VehicleParams) -> dict[str, dict[str, float]]:
    """Body and wheel-hop frequency [Hz] and damping ratio [-]: 2-DOF (analytic linearisation) and each twin."""
    def row(ms: list) -> dict[str, float]:
        return {"f_body": ms[0].fn, "zeta_body": ms[0].zeta, "f_hop": ms[1].fn, "zeta_hop": ms[1].zeta}

    A, _ = MacphersonCorner(vehicle.front, vehicle.kinematics).linearise()
    out = {"2-DOF": row(modes(A))}
    out.update({name: row(twin_modes(tw)) for name, tw in twins.items()})
    return out


def static_rows(tw, vehicle: VehicleParams, zero_run: Trajectory) -> dict[str, float]:
    """Static equilibrium: the twin's preloads against the 2-DOF geometry's (ms g C cos theta0 / |l'(0)| for the
    strut), and how far the twin drifts from qpos = 0 with the post at rest (m, rad)."""
    p = vehicle.front
    g = 9.81
    corner = MacphersonCorner(p, vehicle.kinematics)
    f_strut_2dof = float(p.ms) * g * float(corner.C) * float(corner.cos0) / abs(float(corner.dl0))
    f_tyre, f_strut = tw.info["preload"]
    o = zero_run.outputs
    return {"tyre_load_N": f_tyre, "tyre_load_2dof_N": g * (float(p.ms) + float(p.mu)),
            "strut_force_N": f_strut, "strut_force_2dof_N": f_strut_2dof,
            "drift_zs_m": float(np.max(np.abs(o["zs"]))), "drift_theta_rad": float(np.max(np.abs(o["theta"]))),
            "closure_m": float(np.max(o["closure_error"]))}


def kinematics_rows(tw, vehicle: VehicleParams, thetas: np.ndarray) -> dict[str, np.ndarray]:
    """Camber, caster, kingpin [rad] and strut length change [m] against wheel travel (q's rise, [m]) over arm
    angles ``thetas``: the twin's (its knuckle and steering axis w-q) and the 2-DOF's (kinematics.py)."""
    twin = kinematic_curves(tw, thetas, float(vehicle.kinematics.static_camber))
    corner = MacphersonCorner(vehicle.front, vehicle.kinematics)
    camber, caster, kingpin = corner.kinematics.angles(thetas)
    lth, _ = corner.strut_length(thetas)
    C, th0 = float(vehicle.front.C), float(vehicle.front.theta0)
    travel = C * (np.sin(thetas - th0) + np.sin(th0))
    return {"theta": thetas, "twin": twin,
            "two_dof": {"travel": travel, "camber": camber, "caster": caster, "kingpin": kingpin,
                        "strut": lth - float(corner.l0)}}


def liftoff(load: np.ndarray, dt: float, window: np.ndarray) -> dict[str, float]:
    """Share of the window's time with no tyre load (load <= 0) [-] and the longest such interval [s]."""
    off = load[window] <= 0.0
    longest, run = 0, 0
    for v in off:
        run = run + 1 if v else 0
        longest = max(longest, run)
    return {"share": float(np.mean(off)), "longest_s": longest * dt}


def run_twins(dr: Drive, twins: dict, threads: int = 2) -> dict[str, Trajectory]:
    """Every twin (name -> Twin) on the drive's post input."""
    names = list(twins)
    return dict(zip(names, simulate([twins[n] for n in names], dr.zr, dr.dt, threads=threads), strict=True))
