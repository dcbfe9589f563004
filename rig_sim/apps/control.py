"""``python -m rig_sim.cli twr`` and ``random``: the rig-control commands (docs/control.md).

``twr``: replicate a target (bag or CSV) on the rig and write the drive, FRF, bags and report.

    twr --target BAG_OR_CSV [--channels C ...] [--band 0.5 30] [--edge 1] -o DIR [--vehicle FILE] [--frf FRF.npz]
        [--iterations 8] [--tolerance 0.01] [--gain 1] [--method tikhonov|svd] [--beta 1e-3] [--limit-weight 0.3]
        [--pre-roll 1] [--post-roll 1] [--score T0 T1] [--set KEY=VALUE ...] [--no-bags] [--no-figures]

DIR gets: ``drive.csv`` (the best drive, ``config/tests/drives`` format), ``drive.drv`` (the same drive as RPC III)
and ``drive.yaml`` (its rig test file: ``batch --test DIR/drive.yaml`` replays it), ``frf.npz`` + ``frf.png``
(identified unless ``--frf``),
``iterations/drive_XX.csv``, ``bags/iteration_XX`` (one rosbag2 MCAP bag per run), ``report.md``, ``report.json``,
``convergence.png``, ``time_histories.png``. Exit status 0 when the last run's in-band error is at most
``--tolerance`` (default 1 %; 0: no judgement), 1 otherwise (with a line naming the channel), 2 on bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import yaml

from rig_sim.errors import ParameterError


def add_parsers(sub) -> None:
    """Register the ``twr`` and ``random`` subcommands on an argparse subparsers object."""
    add_twr_parser(sub)
    add_random_parser(sub)


def add_twr_parser(sub) -> argparse.ArgumentParser:
    """Register the ``twr`` subcommand."""
    p = sub.add_parser("twr", help="time waveform replication: iterate the post drives to reproduce a target",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--target", required=True, help="target: a bag (directory or .mcap), a CSV 't [s], <channel> "
                                                    "[<unit>], ...' or an RPC III .rsp / MDF4 .mf4 / TDMS .tdms")
    p.add_argument("--channels", nargs="+", default=None,
                   help="control channels (default: the CSV's columns; for a bag the four strut/shock "
                        "accelerometers, both string pots and acc_cg)")
    p.add_argument("--band", nargs=2, type=float, default=[0.5, 30.0], metavar=("F_LO", "F_HI"),
                   help="control band [Hz] (default 0.5 30)")
    p.add_argument("--edge", type=float, default=1.0,
                   help="cosine roll-off beyond each band edge [octaves] (default 1; 0.5 for wide bands)")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--vehicle", help="vehicle YAML on the rig (default config/vehicles/logan.yaml)")
    p.add_argument("--frf", help="use this stored FRF (.npz from an earlier twr run) instead of identifying")
    p.add_argument("--iterations", type=int, default=8, help="maximum number of runs (default 8)")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="stop when every channel's in-band error <= this fraction; not reached after --iterations: "
                        "exit 1 (default 0.01 = 1 %%; 0: run every iteration and do not judge)")
    p.add_argument("--gain", type=float, default=1.0, help="iteration gain g (0 < g <= 2, default 1)")
    p.add_argument("--method", choices=("tikhonov", "svd"), default="tikhonov", help="regularised inverse")
    p.add_argument("--beta", type=float, default=1e-3, help="regularisation, relative to the largest singular value")
    p.add_argument("--limit-weight", type=float, default=0.3,
                   help="limit-aware regularisation mu: a drive as large as the stroke/velocity/acceleration limits "
                        "allow at a frequency costs as much as a relative response error mu (default 0.3; 0: off)")
    p.add_argument("--free-end-passes", type=int, default=3,
                   help="find the first drive with the response after the target left (partly) free: passes of "
                        "the alternating projection (default 3; 0: the error after the target held; "
                        "docs/control.md)")
    p.add_argument("--score", nargs=2, type=float, default=None, metavar=("T0", "T1"),
                   help="judge only this span of the target [s from its first sample] (errors, --tolerance, the "
                        "best run); the target after T1 is still replicated, as the lead-out that fixes the drive "
                        "up to T1 (give 2-3 s more target than is scored; default: the whole target)")
    p.add_argument("--pre-roll", type=float, default=1.0, help="lead-in before the target [s]")
    p.add_argument("--post-roll", type=float, default=1.0, help="run-out after the target [s]")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a rig parameter of the runs (e.g. velocity_limit=1.5)")
    p.add_argument("--no-bags", action="store_true", help="do not write a bag per iteration")
    p.add_argument("--no-figures", action="store_true",
                   help="no frf.png, convergence.png, time_histories.png (the figures are most of a short run's time)")
    p.set_defaults(func=cmd_twr)
    return p


def process_seconds() -> float:
    """Wall time since this process started [s] (Linux ``/proc``; the interpreter's start-up and imports
    included), or since the first call where ``/proc`` is not there."""
    import os

    try:
        start_ticks = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - _T0


_T0 = time.perf_counter()


def write_drive_test(path: Path, spec, drive_name: str, note: str = "") -> Path:
    """A rig parameters file (``config/tests`` layout) that replays the drive file ``drive_name`` (relative);
    ``note``: comment lines at its top (e.g. where the target's t = 0 is on the drive's time line)."""
    params = {"profile": "drive_file", "drive_file": drive_name, "duration": round(spec.duration, 9),
              "start_delay": 0.0, "sample_period": spec.sample_period, "model": spec.model}
    params.update(spec.rig().overrides())
    head = "# Drive found by rig control (python -m rig_sim.cli twr / random); replay: batch --test <this file>\n"
    head += "".join(f"# {ln}\n" for ln in note.splitlines())
    text = head + yaml.safe_dump({"rig": {"ros__parameters": params}}, sort_keys=False)
    path.write_text(text)
    return path


def end_of_target_note(res) -> str:
    """How far before the target's end the drive is only partly determined (``inverse.future_reach``: 90 % of the
    inverse's anti-causal part), and how much of it the scored span leaves as lead-out."""
    from rig_sim.control.inverse import future_reach

    reach = float(future_reach(res.inverse, 0.9).max())
    lead = res.target.n * res.dt - res.score[1]
    text = (f"the inverse reaches {reach:.2f} s into the future (90 % of its anti-causal part): the drive's last "
            f"{reach:.2f} s before the target's end is only partly fixed by the target")
    if lead >= reach:
        return text + f"; the scored span ends {lead:.2f} s before it"
    return text + (f"; the scored span ends {lead:.2f} s before it -- give the target more lead-out than is scored "
                   f"(--score T0 T1, T1 at least {reach:.1f} s, better 2-3 s, before its end; docs/control.md)")


def cmd_twr(args) -> int:
    """Run the ``twr`` subcommand (see the module doc)."""
    from rig_sim.control import identify, iterate, report, target, unitcheck
    from rig_sim.control.drive import write_drive_file
    from rig_sim.formats import drives
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import apply_overrides
    from rig_sim.rig.profiles import load_drive_file

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ParameterError("-o", str(out), "a folder (it is a file)")
    tg = target.load_target(args.target, args.channels)
    vehicle = load_vehicle(args.vehicle)
    base = iterate.base_spec(tg)
    if args.set:
        base = apply_overrides(base, args.set)
    cfg = iterate.TWRConfig(band=tuple(args.band), edge=args.edge, method=args.method, beta=args.beta, gain=args.gain,
                            max_iterations=args.iterations, tolerance=args.tolerance, pre_roll=args.pre_roll,
                            post_roll=args.post_roll, limit_weight=args.limit_weight,
                            free_end_passes=args.free_end_passes,
                            score=None if args.score is None else tuple(args.score)).validate(tg.dt)
    iterate.score_span(cfg, tg)  # a span outside the target: refused before the identification runs
    out.mkdir(parents=True, exist_ok=True)
    work = out / "iterations"
    if args.frf:
        frf = identify.FRF.load(args.frf)
        print(f"twr: FRF from {args.frf}")
    else:
        t0 = time.perf_counter()
        frf, _, note = identify.identify(vehicle, base, tg.channels, identify.IdentifyConfig(), work)
        if note is not None:
            print(f"twr: identification {note.message}")
        print(f"twr: FRF identified ({frf.info['segments']} averages, {time.perf_counter() - t0:.1f} s)")
    frf.save(out / "frf.npz")
    if not args.no_figures:
        frf.plot(out / "frf.png", cfg.band)
    unit_notes = unitcheck.range_notes(tg) + unitcheck.consistency_notes(tg, frf, cfg.band)
    for note in unit_notes:
        print(f"twr: {note}")
    bags = out / "bags"

    def on_iteration(it, res) -> None:
        if not args.no_bags:
            write_run_bag(res, bags / f"iteration_{it.index:02d}", overwrite=True)

    res = iterate.replicate(tg, vehicle, frf, cfg, base, work, on_iteration, log=lambda s: print(f"twr: {s}"))
    best = res.best
    offset = (f"target t = 0 is drive t = {res.n_pre * res.dt:.6g} s (pre-roll {cfg.pre_roll:g} s); the target ends "
              f"at drive t = {(res.n_pre + tg.n - 1) * res.dt:.6g} s, then {cfg.post_roll:g} s of post-roll")
    end_note = end_of_target_note(res)
    print(f"twr: {end_note}")
    if cfg.score is not None:
        offset += f"\nscored: target {res.score[0]:.6g}-{res.score[1]:.6g} s; the rest is lead-in / lead-out"
    write_drive_file(out / "drive.csv", best.drive, res.dt,
                     comment=f"drive of time waveform replication (python -m rig_sim.cli twr), iteration {best.index}"
                             f"\n{offset}")
    write_drive_test(out / "drive.yaml", dataclasses.replace(best.spec), "drive.csv", offset)
    drives.write_posts(out / "drive.drv", *load_drive_file(out / "drive.csv"))  # the same drive as RPC III
    extra = {"vehicle": args.vehicle or "config/vehicles/logan.yaml", "FRF": args.frf or "identified (frf.npz)",
             "time line": offset.replace("\n", "; "), "end of the target": end_note,
             "tolerance": f"{100 * cfg.tolerance:g} %" if cfg.tolerance > 0 else "none"}
    extra.update({f"unit check {k + 1}": n for k, n in enumerate(unit_notes)})
    rep = report.write_report(res, out, extra, clock=lambda: f"{process_seconds():.1f}", figures=not args.no_figures)
    worst = max(res.iterations[-1].metrics, key=lambda m: m.in_band)
    print(f"twr: best iteration {best.index}: worst in-band error {100 * best.worst_in_band:.3f} %; "
          f"wrote {out / 'drive.csv'}, {rep} ({process_seconds():.1f} s end to end)")
    if best.limit is not None:
        print(f"twr: NOT reached within the actuator limits: the best run's {best.limit.message}; narrow --band or "
              f"raise the limit (--set ...) if the rig allows it")
        return 1
    if cfg.tolerance > 0.0 and worst.in_band > cfg.tolerance:
        print(f"twr: NOT reached: {worst.channel} in-band error {100 * worst.in_band:.3f} % > --tolerance "
              f"{100 * cfg.tolerance:g} % after {len(res.iterations)} runs"
              + (f" ({unit_notes[0]})" if unit_notes else ""))
        return 1
    return 0


def add_random_parser(sub) -> argparse.ArgumentParser:
    """Register the ``random`` subcommand (MIMO random vibration control, ``rig_sim.control.random_control``)."""
    from rig_sim.control.random_config import RandomConfig

    d = RandomConfig()
    p = sub.add_parser("random", help="MIMO random vibration control: drive the posts until the response CPSD "
                                      "meets a spec (ASD breakpoints + coherence, or a CPSD table)",
                       description="Random vibration control: spec -> FRF -> pseudo-inverse -> frames of random "
                                   "drive, corrected per frame. DIR gets drive.csv/.yaml, bag/, frf.npz, report.md/"
                                   ".json, spectra.npz, asd.png, coherence.png, db_history.png. Exit 0: every "
                                   "channel within --tolerance-db at the end; 1: not reached or aborted; 2: bad "
                                   "input or a spec the limits cannot reach (refused before the rig moves). The "
                                   "response bag's test summary page: DIR/bag_summary/summary.html.")
    p.add_argument("--spec", required=True, help="spec: YAML (ASD breakpoints per channel, coherence pairs) or CSV")
    p.add_argument("--channels", nargs="+", default=None, help="control channels (default: the spec's)")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--vehicle", help="vehicle YAML on the rig (default config/vehicles/logan.yaml)")
    p.add_argument("--frf", help="stored FRF (.npz of an earlier twr/random run) instead of identifying")
    p.add_argument("--frames", type=int, default=d.frames, help=f"control frames, ramp included (default {d.frames})")
    p.add_argument("--frame", type=int, default=d.frame, help=f"samples per frame (default {d.frame})")
    p.add_argument("--nperseg", type=int, default=d.nperseg,
                   help=f"samples per CPSD segment: line spacing 1/(nperseg dt) (default {d.nperseg})")
    p.add_argument("--start-db", type=float, default=d.start_db, help=f"open-loop level [dB] (default {d.start_db:g})")
    p.add_argument("--ramp-frames", type=int, default=d.ramp_frames,
                   help=f"frames from the start level to full (default {d.ramp_frames})")
    p.add_argument("--averages", type=int, default=d.averages, help=f"frames averaged (default {d.averages})")
    p.add_argument("--gain", type=float, default=d.gain, help=f"correction gain 0..1 (default {d.gain:g})")
    p.add_argument("--beta", type=float, default=d.beta, help=f"inverse regularisation (default {d.beta:g})")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the random phases")
    p.add_argument("--tolerance-db", type=float, default=1.0,
                   help="RMS dB error per channel that counts as reached (default 1.0 dB)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a rig parameter")
    p.add_argument("--no-bag", action="store_true", help="do not write the response bag (nor its summary page)")
    p.add_argument("--no-summary", action="store_true", help="no test summary page of the response bag")
    p.set_defaults(func=cmd_random)
    return p


def cmd_random(args) -> int:
    """Run the ``random`` subcommand (see its help)."""
    from rig_sim.control import identify, random_report, random_spec
    from rig_sim.control.drive import run_drive, write_drive_file
    from rig_sim.control.random_control import RandomConfig, run_random
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec, apply_overrides

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ParameterError("-o", str(out), "a folder (it is a file)")
    spec = random_spec.load_spec(args.spec)
    if args.channels:
        spec = spec.select(args.channels)
    cfg = RandomConfig(frame=args.frame, nperseg=args.nperseg, frames=args.frames, start_db=args.start_db,
                       ramp_frames=args.ramp_frames, averages=args.averages, gain=args.gain, beta=args.beta,
                       seed=args.seed).validate()
    vehicle = load_vehicle(args.vehicle)
    base = apply_overrides(TestSpec(profile="drive_file", drive_file="-", start_delay=0.0), args.set)
    out.mkdir(parents=True, exist_ok=True)
    if args.frf:
        frf = identify.FRF.load(args.frf)
        print(f"random: FRF from {args.frf}")
    else:
        frf, _, note = identify.identify(vehicle, base, spec.channels, identify.IdentifyConfig(), out)
        if note is not None:
            print(f"random: identification {note.message}")
        print(f"random: FRF identified ({frf.info['segments']} averages)")
    frf.save(out / "frf.npz")  # kept even when the spec is refused: identifying it took a run
    res = run_random(frf, spec, vehicle, base, cfg, log=lambda s: print(f"random: {s}"))
    frf.plot(out / "frf.png", spec.band)  # after the limit pre-check: a refused spec costs no figure
    run_spec, run = run_drive(res.drive, base, vehicle, out / "drive.csv", test_id="random")
    write_drive_file(out / "drive.csv", res.drive, base.sample_period,
                     comment="drive of random vibration control (python -m rig_sim.cli random); t = 0 at rest")
    write_drive_test(out / "drive.yaml", run_spec, "drive.csv")
    page = None
    if not args.no_bag:
        write_run_bag(run, out / "bag", overwrite=True)
        if not args.no_summary:  # the response bag's one-page test summary, as after any batch run
            from analysis.summary import run_after_test

            page = run_after_test(out / "bag", out / "bag_summary", log=lambda m: print(f"random: {m}"))
    extra = {"vehicle": args.vehicle or "config/vehicles/logan.yaml", "FRF": args.frf or "identified (frf.npz)",
             "time line": "drive t = 0 at rest: frame k starts at k x frame samples",
             "test summary page of the response bag": str(page) if page else "not written"}
    rep = random_report.write_report(res, out, args.tolerance_db, extra, clock=lambda: f"{process_seconds():.1f}")
    final = res.rms_db[-1]
    worst = int(final.argmax())
    if res.aborted or final[worst] > args.tolerance_db:
        why = res.aborted or (f"{spec.channels[worst]} at {final[worst]:.2f} dB RMS > --tolerance-db "
                              f"{args.tolerance_db:g} after {len(res.rms_db)} frames")
        print(f"random: NOT reached: {why}; wrote {rep}")
        return 1
    print(f"random: reached: every channel within {args.tolerance_db:g} dB RMS (worst {spec.channels[worst]} "
          f"{final[worst]:.2f} dB) from frame {res.converged_frame(args.tolerance_db)}; wrote {rep}")
    return 0
