"""Human CLI of rig_sim (``python -m rig_sim.cli``; no ROS needed).

    modes [--vehicle FILE] [--json]                 natural frequencies and damping (corner and full vehicle)
    run --test FILE [--set key=value ...] -o DIR [--vehicle FILE] [--block-size N] [--json]
                                                    one test offline: time histories to DIR/<test_id>.csv and a
                                                    plot to DIR/<test_id>.png, summary to stdout

``--set`` takes a ``TestSpec`` field (``amplitude=0.01``) or a rig parameter (``velocity_limit=2``, merged into
``parameters_yaml``); values are parsed as YAML scalars. SI units everywhere except the plot's angle axis,
which is in degrees (labelled). Exit status: 0 finished, 3 test ended in an actuator fault, 2 bad input,
4 simulation blew up.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

from rig_sim.bag.errors import one_line_warnings
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.layout import CORNERS
from rig_sim.rig import preflight
from rig_sim.rig.description import apply_overrides, load_test


def _load_vehicle(path: str | None):
    from rig_sim.model.params import load_vehicle

    return load_vehicle(path)


def modes_table(vehicle) -> dict[str, list[dict]]:
    """Modes of the paper corner and of the full vehicle (linearised about static equilibrium)."""
    from rig_sim.model.corner import MacphersonCorner
    from rig_sim.model.full_vehicle import FullVehicle
    from rig_sim.model.linear import modes

    out = {}
    for name, plant in (("corner", MacphersonCorner(vehicle.front, vehicle.kinematics)),
                        ("full_vehicle", FullVehicle(vehicle))):
        A, _ = plant.linearise()
        rows = []
        for m in modes(A):
            shape = np.abs(m.shape[: plant.n_states // 2])
            names = getattr(plant, "dof_names", None) or plant.state_names[::2]
            rows.append({"fn_hz": m.fn, "zeta": m.zeta, "fd_hz": m.fd, "dominant": names[int(np.argmax(shape))]})
        out[name] = rows
    return out


def write_csv(result, path: Path) -> list[str]:
    """Every time history of a run, one row per sample, SI units in the column names. Returns the columns."""
    cols: dict[str, np.ndarray] = {"t_s": result.t}
    units = {"command_displacement": "m", "command_velocity": "m_s", "command_acceleration": "m_s2",
             "displacement": "m", "velocity": "m_s", "acceleration": "m_s2", "flags": "bits"}
    for f, u in units.items():
        for i, c in enumerate(CORNERS):
            cols[f"post_{c}_{f}_{u}"] = result.actuator[f][i]
    cols["heave_m"] = result.suspension["heave"]
    cols["pitch_rad"] = result.suspension["pitch"]
    cols["roll_rad"] = result.suspension["roll"]
    cunits = {"zs": "m", "theta": "rad", "theta_dot": "rad_s", "theta_ddot": "rad_s2", "zu": "m",
              "strut_length_change": "m", "strut_length_rate": "m_s", "d": "m", "v": "m_s", "camber": "rad",
              "caster": "rad", "kingpin": "rad", "zs_ddot": "m_s2", "zu_ddot": "m_s2"}
    for c in CORNERS:
        for f, u in cunits.items():
            cols[f"{c}_{f}_{u}"] = result.suspension[c][f]
    for name, val in result.sensors.items():
        cols[f"{name}_{'m' if name.startswith('disp') else 'm_s2'}"] = val
    names = list(cols)
    data = np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow([repr(float(v)) if not float(v).is_integer() else str(int(v)) for v in row])
    return names


def plot_run(result, path: Path) -> None:
    """Four panels: post displacements, body accelerometers, FL suspension d and control-arm angle (deg)."""
    from analysis.figures import grid_and_legends, stack_figure

    t = result.t
    fig = stack_figure(10, 11, title=True)
    ax = fig.subplots(4, 1, sharex=True)
    for i, c in enumerate(CORNERS):
        ax[0].plot(t, 1e3 * result.actuator["displacement"][i], label=f"post {c.upper()}")
    ax[0].plot(t, 1e3 * result.actuator["command_displacement"][0], "k:", lw=0.8, label="command FL")
    ax[0].set_ylabel("post displacement [mm]")
    for name in ("acc_strut_fl", "acc_shock_rl", "acc_seat", "acc_cg"):
        ax[1].plot(t, result.sensors[name], label=name)
    ax[1].set_ylabel("body acceleration [m/s$^2$]")
    ax[2].plot(t, 1e3 * result.suspension["fl"]["d"], label="FL d (zs - zu)")
    ax[2].plot(t, 1e3 * result.suspension["fl"]["zs"], label="FL zs")
    ax[2].set_ylabel("displacement [mm]")
    ax[3].plot(t, np.degrees(result.suspension["fl"]["theta"]), label="FL control-arm angle theta")
    ax[3].plot(t, np.degrees(result.suspension["fl"]["camber"]), label="FL camber change")
    ax[3].set_ylabel("angle [deg]")
    ax[3].set_xlabel("time [s]")
    grid_and_legends(ax, loc="upper right", fontsize=8)
    spec = result.spec
    title = f"{spec.test_id or spec.profile}: {spec.profile}, {spec.mode}, model {spec.model} -- {result.status}"
    if result.reason:
        title += f"\n{result.reason}"
        fig.subplots_adjust(top=1.0 - 0.6 / 11)  # room for the second line
    ax[0].set_title(title)
    fig.savefig(path, dpi=110)


def _summary(result) -> dict:
    from analysis.run_metrics import rms_metrics, step_metrics

    out = {"test_id": result.spec.test_id, "profile": result.spec.profile, "model": result.spec.model,
           "status": result.status, "reason": result.reason, "samples": result.n,
           "fault": None if result.fault is None else {"post": result.fault.post, "limit": result.fault.limit,
                                                        "value": result.fault.value, "t": result.fault.t}}
    if result.spec.profile == "step" and result.status == "finished":
        out["step"] = step_metrics(result)
    elif result.spec.profile.startswith("iso") and result.status == "finished":
        out["rms"] = rms_metrics(result)
    out["peak"] = {name: float(np.max(np.abs(v))) for name, v in result.sensors.items()}
    return out


def cmd_modes(args) -> int:
    table = modes_table(_load_vehicle(args.vehicle))
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    for name, rows in table.items():
        print(f"{name}:")
        print(f"  {'fn [Hz]':>9} {'zeta [-]':>9} {'fd [Hz]':>9}  dominant")
        for r in rows:
            print(f"  {r['fn_hz']:9.3f} {r['zeta']:9.3f} {r['fd_hz']:9.3f}  {r['dominant']}")
    return 0


def cmd_run(args) -> int:
    from rig_sim.engine.run import run_test

    spec = apply_overrides(load_test(args.test), args.set or [])
    vehicle = _load_vehicle(args.vehicle)
    preflight.gate(spec, vehicle, args.run_into_limits, lambda m: print(m, file=sys.stderr))
    if spec.profile == "measured":  # what the road is (docs/measured_data.md)
        from rig_sim.rig.measured import describe
        print(describe(spec, vehicle), file=sys.stderr)
    outdir = Path(args.output)
    try:  # before the run: a bad output path is reported at once
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        found = "an existing file" if outdir.exists() else exc.strerror
        raise ParameterError("--output", str(outdir), f"a folder that can be created (found: {found})") from None
    result = run_test(spec, vehicle, block_size=args.block_size)
    stem = spec.test_id or spec.profile
    csv_path, png_path = outdir / f"{stem}.csv", outdir / f"{stem}.png"
    write_csv(result, csv_path)
    plot_run(result, png_path)
    summary = _summary(result)
    summary["csv"], summary["png"] = str(csv_path), str(png_path)
    if not args.no_summary:  # the test's bag and its one-page summary (analysis.summary), as after a live session
        from analysis.summary import run_after_test
        from rig_sim.recording import write_run_bag

        bag = write_run_bag(result, outdir / f"{stem}_bag", block_size=args.block_size, overwrite=True)
        page = run_after_test(bag, outdir / f"{stem}_summary", log=lambda m: print(m, file=sys.stderr))
        summary["bag"], summary["summary_html"] = str(bag), str(page) if page else None
    if args.json:
        print(json.dumps(summary, indent=2, default=lambda o: None if isinstance(o, float) and math.isnan(o) else o))
    else:
        print(f"{stem}: {result.status} after {result.n} samples ({result.t[-1]:.3f} s) {result.reason}")
        for k in ("step", "rms"):
            for name, val in summary.get(k, {}).items():
                print(f"  {name:>18} = {val:.6g}")
        print(f"  wrote {csv_path} and {png_path}")
        if summary.get("summary_html"):
            print(f"  summary: {summary['summary_html']} (bag {summary['bag']})")
    return 0 if result.status == "finished" else 3


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m rig_sim.cli", description="rig_sim offline tools (SI units)")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("modes", help="natural frequencies and damping ratios")
    m.add_argument("--vehicle", help="vehicle YAML (default config/vehicles/logan.yaml)")
    m.add_argument("--json", action="store_true", help="machine-readable output")
    m.set_defaults(func=cmd_modes)
    r = sub.add_parser("run", help="run one test offline to CSV + PNG")
    r.add_argument("--test", required=True, help="test YAML, e.g. config/tests/step.yaml")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a TestSpec field or rig parameter")
    r.add_argument("-o", "--output", required=True, help="output folder")
    r.add_argument("--vehicle", help="vehicle YAML (default config/vehicles/logan.yaml)")
    r.add_argument("--block-size", type=int, default=100, help="samples per block (result does not depend on it)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.add_argument("--no-summary", action="store_true",
                   help="skip the bag + one-page summary (DIR/<test>_bag, DIR/<test>_summary/summary.html)")
    r.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)
    r.set_defaults(func=cmd_run)
    from rig_sim.apps.control import add_parsers as add_control_parsers  # twr, random (docs/control.md)

    add_control_parsers(sub)
    from rig_sim.apps.road import add_parser as add_road_parser  # measured-road preview (docs/measured_data.md)
    add_road_parser(sub)
    from rig_sim.apps.validate import add_parser as add_validate_parser  # the MuJoCo twins (docs/validation.md)
    add_validate_parser(sub)
    from analysis.info import add_parser as add_info_parser  # rig_sim bag info BAG (as ros2 bag info)
    add_info_parser(sub.add_parser("bag", help="bag tools").add_subparsers(dest="bag_command", required=True))
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    one_line_warnings("rig_sim")
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"simulation error: {exc}", file=sys.stderr)
        return 4
    except OSError as exc:  # e.g. the output folder is read-only or the disk is full
        print(f"error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
