"""``python -m rig_sim.cli validate [--quick] [-o DIR]``: the 2-DOF corner against its MuJoCo twins.

What the paper did with ADAMS/Car (Section 2, Fig. 3), with open tools: (1) the paper's corner built in MuJoCo
equals ``run_test`` (the set-up check); (2) the true Macpherson linkage from the hard points of the vehicle file
against the 2-DOF -- static equilibrium, modes, camber/caster/kingpin against travel, the step test (with the
conventional quarter car), the ISO class C road (Table 4's five RMS outputs, NRMSE), lift-off on a class D road;
each 2-DOF assumption switched on in the twin one at a time to attribute every difference; (3) the Table 3 design
through both models, PCC side by side. Writes DIR/report.md, DIR/validation.json and DIR/*.png
(default DIR: out/validation); docs/validation.md is written from them. ``--quick``: short runs, small N (the
test's mode, ~30 s). Exit 0; 2 on bad input; 4 on a simulation fault (blow-up, strut bottoming).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError

#: run lengths [s], transients [s] and the design size of the two modes
PROTOCOL = {
    "full": {"step": 5.0, "road": 33.0, "transient": 3.0, "road_d": 33.0, "road_e": 13.0, "n": 300,
             "pcc_road": 10.0, "pcc_transient": 2.0},
    "quick": {"step": 2.0, "road": 3.0, "transient": 1.0, "road_d": 3.0, "road_e": 3.0, "n": 12, "pcc_road": 2.0,
              "pcc_transient": 0.5},
}


def add_parser(sub) -> argparse.ArgumentParser:
    """Register the ``validate`` subcommand."""
    p = sub.add_parser("validate", help="the 2-DOF corner against its MuJoCo multibody twins (docs/validation.md)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="short runs and N = 12 designs (~30 s)")
    p.add_argument("-o", "--output", default="out/validation", help="output folder (default out/validation)")
    p.add_argument("--vehicle", help="vehicle YAML with a multibody section (default config/vehicles/logan.yaml)")
    p.add_argument("--threads", type=int, default=2, help="rollout threads (default 2)")
    p.add_argument("--n", type=int, help="designs of the sensitivity cross-check (default 300; --quick 12)")
    p.set_defaults(func=cmd_validate)
    return p


def cmd_validate(args: argparse.Namespace) -> int:
    """Run the validation, write the report, print where it is."""
    proto = dict(PROTOCOL["quick" if args.quick else "full"])
    if args.n is not None:
        if args.n < 8:
            raise ParameterError("--n", args.n, "an integer >= 8 (designs of the PCC cross-check)")
        proto["n"] = args.n
    if args.threads < 1:
        raise ParameterError("--threads", args.threads, "an integer >= 1")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    res = run_validation(out, proto, args.vehicle, args.threads)
    (out / "validation.json").write_text(json.dumps(res, indent=1, default=float) + "\n", encoding="utf-8")
    from rig_sim.multibody.report import write_report

    write_report(out / "report.md", res)
    print(f"validate: {res['timing']['total_s']:.1f} s; wrote {out / 'report.md'}, validation.json and figures")
    return 0


def run_validation(out: Path, proto: dict, vehicle_path: str | None, threads: int) -> dict:
    """Every comparison of the module doc; figures into ``out``; the numbers as a JSON-able dict."""
    from rig_sim.model.params import load_vehicle
    from rig_sim.multibody.hardpoints import load_multibody
    from rig_sim.multibody.mjtimer import profiler_clock_off

    t0 = time.perf_counter()
    veh = load_vehicle(vehicle_path)
    mb = load_multibody(vehicle_path, veh)
    timing: dict[str, float] = {}
    res: dict = {"protocol": proto}

    def stage(name: str, fn, *a) -> None:
        s = time.perf_counter()
        res[name] = fn(*a)
        timing[f"{name}_s"] = time.perf_counter() - s

    with profiler_clock_off():  # also for the linearisations and sweeps (simulate() does it for the rollouts)
        stage("setup_check", _setup_check, veh, proto)
        stage("linkage", _linkage, veh, mb, out)
        stage("step", _step, veh, mb, proto, out)
        stage("road_c", _road_c, veh, mb, proto, threads, out)
        stage("road_d", _road_d, veh, mb, proto, threads)
        stage("pcc", _pcc, veh, mb, proto, threads)
    timing["total_s"] = time.perf_counter() - t0
    res["timing"] = timing
    return res


def _setup_check(veh, proto: dict) -> dict:
    """Item (1): the paper's corner in MuJoCo against run_test, max relative difference per output."""
    from rig_sim.multibody.compare import drive, road_spec
    from rig_sim.multibody.paper_corner import paper_corner
    from rig_sim.multibody.simulate import simulate
    from rig_sim.rig.description import TestSpec

    rows = {}
    for name, spec in (("step", TestSpec(profile="step", model="corner", duration=proto["step"])),
                       ("road C", road_spec("C", proto["road"]))):
        dr = drive(spec, veh)
        tr = simulate([paper_corner(veh.front, dr.dt)], dr.zr, dr.dt)[0]
        rows[name] = {k: float(np.max(np.abs(tr.outputs[k] - dr.two_dof[k])) / np.max(np.abs(dr.two_dof[k])))
                      for k in ("zs", "theta", "zs_ddot", "theta_ddot", "d", "v")}
    return rows


def _linkage(veh, mb, out: Path) -> dict:
    """Static equilibrium, modes (2-DOF, twin, each switch), kinematic curves and their figure."""
    from rig_sim.multibody.compare import kinematics_rows, modes_rows, static_rows, twins_for
    from rig_sim.multibody.figures import kinematics_figure
    from rig_sim.multibody.simulate import simulate

    twins = twins_for(mb, veh, 0.001)
    nominal = twins["Macpherson twin"]
    zero = simulate([nominal], np.zeros(2001), 0.001)[0]
    thetas = np.linspace(-0.16, 0.16, 33)
    kin = kinematics_rows(nominal, veh, thetas)
    kinematics_figure(out / "kinematics.png", kin)
    slope = {m: float(np.polyfit(k["travel"][15:18], k["strut"][15:18], 1)[0])
             for m, k in (("twin", kin["twin"]), ("2-DOF", kin["two_dof"]))}
    ranges = {m: {a: [float(np.degrees(k[a].min())), float(np.degrees(k[a].max()))]
                  for a in ("camber", "caster", "kingpin")} for m, k in (("twin", kin["twin"]),
                                                                        ("2-DOF", kin["two_dof"]))}
    return {"static": static_rows(nominal, veh, zero), "modes": modes_rows(twins, veh),
            "motion_ratio": slope, "angle_ranges_deg_over_travel": ranges,
            "travel_mm": [float(kin["two_dof"]["travel"][0] * 1e3), float(kin["two_dof"]["travel"][-1] * 1e3)]}


def _step(veh, mb, proto: dict, out: Path) -> dict:
    """The paper's heave step (Fig. 3 analogue): 2-DOF, twin, conventional quarter car; peaks and the figure."""
    from rig_sim.engine.integrator import integrate
    from rig_sim.model.quarter_car import QuarterCar
    from rig_sim.multibody.compare import drive
    from rig_sim.multibody.figures import step_figure
    from rig_sim.multibody.macpherson import macpherson
    from rig_sim.multibody.simulate import simulate
    from rig_sim.multibody.sweep import kinematic_curves
    from rig_sim.rig.description import TestSpec

    dr = drive(TestSpec(profile="step", model="corner", duration=proto["step"]), veh)
    tw = macpherson(mb, veh.front, veh.kinematics, dt=dr.dt)
    tr = simulate([tw], dr.zr, dr.dt)[0]
    qc = QuarterCar.from_corner(veh.front)
    A, B = qc.linearise()
    x = integrate(qc.derivatives, np.zeros(4), dr.zr, dr.dt)
    qc_acc = A[1] @ x + B[1] * dr.zr
    curves = {"2-DOF (modified geometry)": dr.two_dof["zs_ddot"], "Macpherson twin (MuJoCo)": tr.outputs["zs_ddot"],
              "quarter car (wheel rate ks MR^2)": qc_acc}
    step_figure(out / "step_acc.png", dr.ref.t, dr.zr, curves)
    two = dr.two_dof
    th = tr.outputs["theta"]
    kin = kinematic_curves(tw, np.linspace(th.min(), th.max(), 9), float(veh.kinematics.static_camber))
    deg = lambda a: [float(np.degrees(a.min())), float(np.degrees(a.max()))]  # noqa: E731
    return {"peaks": {name: {"max_acc_m_s2": float(np.max(y)), "min_acc_m_s2": float(np.min(y))}
                      for name, y in curves.items()},
            "angles_deg": {"2-DOF": {a: deg(two[a]) for a in ("camber", "caster", "kingpin")},
                           "twin": {a: deg(kin[a]) for a in ("camber", "caster", "kingpin")}}}


def _road_c(veh, mb, proto: dict, threads: int, out: Path) -> dict:
    """ISO class C road at the tyre: Table 4's RMS outputs and NRMSE, twin and each switch; the figure."""
    from rig_sim.multibody.compare import drive, rms_rows, road_spec, run_twins, twins_for
    from rig_sim.multibody.figures import road_figure

    dr = drive(road_spec("C", proto["road"]), veh)
    twins = twins_for(mb, veh, dr.dt)
    trajs = run_twins(dr, twins, threads)
    t_end = dr.ref.t[-1]
    road_figure(out / "road_c.png", dr.ref.t, (max(0.0, t_end - 3.0), t_end),
                {"2-DOF": dr.two_dof, "Macpherson twin": trajs["Macpherson twin"].outputs,
                 "twin with the strut w-p on the arm": trajs["only: strut w-p on the arm"].outputs})
    closure = {n: float(np.max(tr.outputs["closure_error"])) for n, tr in trajs.items()}
    return {"rms": rms_rows(dr, trajs, proto["transient"]), "closure_max_m": closure}


def _road_d(veh, mb, proto: dict, threads: int) -> dict:
    """ISO class D (and E, shorter: on its 33 s road the twin's strut reaches the rebound stop at 15.7 s) roads:
    the share of time without tyre load, unilateral and linear twin and the 2-DOF; a strut that bottoms out on a
    road is reported, not raised."""
    from rig_sim.multibody.compare import drive, liftoff, road_spec
    from rig_sim.multibody.macpherson import Options, macpherson
    from rig_sim.multibody.simulate import StrutLimit, simulate

    out = {}
    for cls in ("D", "E"):
        dr = drive(road_spec(cls, proto["road_d" if cls == "D" else "road_e"]), veh)
        w = dr.ref.t >= proto["transient"]
        p = veh.front
        load_2dof = 9.81 * (float(p.ms) + float(p.mu)) + float(p.kt) * (dr.zr - dr.two_dof["zu"])
        row: dict = {"2-DOF linear (would-be)": liftoff(load_2dof, dr.dt, w)}
        try:
            uni, lin = simulate([macpherson(mb, p, veh.kinematics, dt=dr.dt),
                                 macpherson(mb, p, veh.kinematics, Options(tyre="linear"), dr.dt)], dr.zr, dr.dt,
                                threads=threads)
        except StrutLimit as exc:
            row["twin"] = {"error": str(exc)}
            out[cls] = row
            continue
        row["twin unilateral"] = liftoff(uni.outputs["tyre_load"], dr.dt, w)
        row["twin linear (would-be)"] = liftoff(lin.outputs["tyre_load"], dr.dt, w)
        row["rms_unilateral_vs_linear"] = {k: float(np.sqrt(np.mean(uni.outputs[k][w] ** 2))
                                                    / np.sqrt(np.mean(lin.outputs[k][w] ** 2)) - 1.0)
                                           for k in ("zs_ddot", "theta_ddot", "theta", "d", "v")}
        row["strut_travel_mm"] = [float(1e3 * uni.outputs["strut_length_change"].min()),
                                  float(1e3 * uni.outputs["strut_length_change"].max())]
        row["closure_max_m"] = float(np.max(uni.outputs["closure_error"]))
        out[cls] = row
    return out


def _pcc(veh, mb, proto: dict, threads: int) -> dict:
    """Item (4): the Table 3 design (N designs, one road) through the 2-DOF and the twin; PCC with Fisher CIs."""
    from analysis.campaign.design import design_matrix
    from analysis.campaign.spec import load_campaign
    from analysis.stats import pcc
    from rig_sim.engine.run import run_batch
    from rig_sim.multibody.compare import TABLE4, road_spec
    from rig_sim.multibody.sensitivity import twin_rms
    from rig_sim.paths import config_dir

    camp = load_campaign(config_dir() / "campaigns" / "paper_table3.yaml", n=proto["n"])
    X = design_matrix(camp)
    designs = [veh.front.replace(**{k: float(X[i, j]) for j, k in enumerate(camp.names)}) for i in range(len(X))]
    spec = road_spec("C", proto["pcc_road"])
    s = time.perf_counter()
    b = run_batch(spec, designs, veh, channels=list(TABLE4), state=False)
    w = b.t >= proto["pcc_transient"]
    Y2 = np.column_stack([np.sqrt(np.mean(b.outputs[k][:, w] ** 2, axis=1)) for k in TABLE4])
    t2 = time.perf_counter() - s
    s = time.perf_counter()
    Ym = twin_rms(designs, mb, veh.kinematics, b.post[0], spec.sample_period, proto["pcc_transient"], TABLE4,
                  threads=threads)
    tm = time.perf_counter() - s
    tables = {}
    for name, Y in (("2-DOF", Y2), ("twin", Ym)):
        t = pcc(X, Y, camp.names, list(TABLE4))
        tables[name] = {"r": t.r.tolist(), "lo": t.lo.tolist(), "hi": t.hi.tolist()}
    return {"n": len(X), "inputs": camp.names, "outputs": list(TABLE4), "tables": tables,
            "rms_mean": {"2-DOF": Y2.mean(axis=0).tolist(), "twin": Ym.mean(axis=0).tolist()},
            "seconds": {"2-DOF": t2, "twin": tm}, "road_s": proto["pcc_road"], "transient_s": proto["pcc_transient"]}

