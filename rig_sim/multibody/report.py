"""``report.md`` of ``validate``: the results dict as markdown tables (units in the headers)."""

from __future__ import annotations

from pathlib import Path

OUT_LABEL = {"zs_ddot": "acc_zs [m/s²]", "theta_ddot": "θ̈ [rad/s²]", "theta": "θ [rad]", "d": "d [m]",
             "v": "V [m/s]"}


def _md(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |"
                                                                            for r in rows]


def _pct(a: float, b: float) -> str:
    return f"{100.0 * (a / b - 1.0):+.1f} %"


def _setup(res: dict) -> list[str]:
    rows = [[name] + [f"{v:.1e}" for v in r.values()] for name, r in res["setup_check"].items()]
    keys = list(next(iter(res["setup_check"].values())))
    return ["## (1) Set-up check: the paper's corner in MuJoCo vs run_test (max |diff| / max |run_test|)", "",
            *_md(["test", *keys], rows), ""]


def _linkage(res: dict) -> list[str]:
    lk = res["linkage"]
    st = lk["static"]
    lines = ["## Static equilibrium", "", *_md(["quantity", "twin", "2-DOF geometry"], [
        ["tyre load [N]", f"{st['tyre_load_N']:.1f}", f"{st['tyre_load_2dof_N']:.1f}"],
        ["strut force [N]", f"{st['strut_force_N']:.1f}", f"{st['strut_force_2dof_N']:.1f}"]]), "",
        f"Post at rest for 2 s: the twin drifts at most {st['drift_zs_m']:.1e} m (zs), {st['drift_theta_rad']:.1e} "
        f"rad (θ); loop gap at most {st['closure_m']:.1e} m.", "",
        f"Strut length change per wheel travel at static: twin {lk['motion_ratio']['twin']:.4f}, 2-DOF "
        f"{lk['motion_ratio']['2-DOF']:.4f} (m/m).", "", "## Modes", ""]
    base = lk["modes"]["2-DOF"]
    rows = []
    for name, r in lk["modes"].items():
        rows.append([name] + [f"{r[k]:.3f}" + ("" if name == "2-DOF" else f" ({_pct(r[k], base[k])})")
                              for k in ("f_body", "zeta_body", "f_hop", "zeta_hop")])
    lines += [*_md(["model", "body f [Hz]", "body ζ", "wheel-hop f [Hz]", "wheel-hop ζ"], rows), ""]
    ang = lk["angle_ranges_deg_over_travel"]
    lines += [f"## Kinematics over wheel travel {lk['travel_mm'][0]:.0f} … {lk['travel_mm'][1]:.0f} mm "
              "(figure kinematics.png)", "",
              *_md(["angle [deg]", "twin min … max", "2-DOF min … max"],
                   [[a, f"{ang['twin'][a][0]:.2f} … {ang['twin'][a][1]:.2f}",
                     f"{ang['2-DOF'][a][0]:.2f} … {ang['2-DOF'][a][1]:.2f}"] for a in ("camber", "caster", "kingpin")]),
              ""]
    return lines


def _step(res: dict) -> list[str]:
    st = res["step"]
    rows = [[n, f"{v['max_acc_m_s2']:.3f}", f"{v['min_acc_m_s2']:.3f}"] for n, v in st["peaks"].items()]
    ang = st["angles_deg"]
    return ["## Step test (figure step_acc.png)", "", *_md(["model", "max acc_zs [m/s²]", "min acc_zs [m/s²]"], rows),
            "", *_md(["angle during the step [deg]", "twin", "2-DOF", "paper Fig. 7"],
                     [[a, f"{ang['twin'][a][0]:.2f} … {ang['twin'][a][1]:.2f}",
                       f"{ang['2-DOF'][a][0]:.2f} … {ang['2-DOF'][a][1]:.2f}", fig7]
                      for a, fig7 in (("camber", "-"), ("caster", "3.9 … 4.1"), ("kingpin", "10.9 … 11.4"))]), ""]


def _road(res: dict) -> list[str]:
    rc = res["road_c"]["rms"]
    base = rc["2-DOF"]
    keys = list(OUT_LABEL)
    rows = [["2-DOF"] + [f"{base[k]:.4g}" for k in keys]]
    rows += [[n] + [f"{r[k]:.4g} ({_pct(r[k], base[k])})" for k in keys] for n, r in rc.items() if n != "2-DOF"]
    nr = [[n] + [f"{r['nrmse:' + k]:.3f}" for k in keys] for n, r in rc.items() if n != "2-DOF"]
    clos = max(res["road_c"]["closure_max_m"].values())
    lines = ["## ISO class C road at the tyre: RMS (difference to the 2-DOF; figure road_c.png)", "",
             *_md(["model", *[OUT_LABEL[k] for k in keys]], rows), "", "NRMSE of the time histories against the "
             "2-DOF:", "", *_md(["model", *keys], nr), "", f"Largest loop gap on this road: {clos:.1e} m.", ""]
    for cls, rd in res["road_d"].items():
        lines += [f"## ISO class {cls} road at the tyre: time without tyre load", ""]
        lo = [[n, f"{100 * v['share']:.2f} %", f"{v['longest_s'] * 1e3:.0f} ms"] for n, v in rd.items()
              if isinstance(v, dict) and "share" in v]
        lines += [*_md(["model", "share of time", "longest interval"], lo), ""]
        if "twin" in rd:
            lines += [f"Twin: {rd['twin']['error']}", ""]
        else:
            lines += ["RMS, unilateral against linear twin: " + ", ".join(
                f"{k} {100 * v:+.2f} %" for k, v in rd["rms_unilateral_vs_linear"].items()) +
                f"; strut travel {rd['strut_travel_mm'][0]:.1f} … {rd['strut_travel_mm'][1]:.1f} mm; loop gap "
                f"at most {rd['closure_max_m']:.1e} m.", ""]
    return lines


def _pcc(res: dict) -> list[str]:
    pc = res["pcc"]
    ins, outs = pc["inputs"], pc["outputs"]
    lines = [f"## Sensitivity cross-check: Table 3 design, N = {pc['n']}, one class C road, "
             f"{pc['road_s'] - pc['transient_s']:g} s window (PCC [95 % Fisher CI])", ""]
    rows = []
    for a, o in enumerate(outs):
        for model in ("2-DOF", "twin"):
            t = pc["tables"][model]
            rows.append([f"{OUT_LABEL[o]} {model}"] + [f"{t['r'][a][b]:+.3f} [{t['lo'][a][b]:+.2f}, "
                                                       f"{t['hi'][a][b]:+.2f}]" for b in range(len(ins))])
    lines += [*_md(["output, model", *ins], rows), ""]
    for model in ("2-DOF", "twin"):
        r = pc["tables"][model]["r"]
        overall = {ins[b]: sum(abs(r[a][b]) for a in range(len(outs))) for b in range(len(ins))}
        order = sorted(overall, key=overall.get, reverse=True)
        lines.append(f"Overall Σ|PCC|, {model}: " + ", ".join(f"{k} {overall[k]:.3f}" for k in order))
        lines.append("")
    lines.append(f"Time: 2-DOF {pc['seconds']['2-DOF']:.1f} s, twin {pc['seconds']['twin']:.1f} s.")
    return [*lines, ""]


def write_report(path: Path, res: dict) -> None:
    """Write the markdown report of ``validate``'s results."""
    tm = res["timing"]
    lines = ["# validate: the 2-DOF corner against its MuJoCo twins", "",
             f"Protocol: {res['protocol']}; total {tm['total_s']:.1f} s (" +
             ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in tm.items() if k != "total_s") + ").", ""]
    for part in (_setup, _linkage, _step, _road, _pcc):
        lines += part(res)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
