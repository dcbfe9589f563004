"""``python -m rig_sim.cli road FILE``: what a measured road is and what it will do to the posts, before anything
moves (docs/measured_data.md).

    road FILE [--speed V] [--duration T] [--vehicle FILE] [--set KEY=VALUE ...] [--plot PNG] [--json]

Prints the profile (length, step, tracks, speed), each track's ISO 8608 class (PSD fit at n0 = 0.1 cycles/m) and
the pre-flight peaks of the posts' stroke, velocity and acceleration against the rig's limits for the
``profile: measured`` test of the whole road (or ``--duration`` seconds of it). ``--plot`` draws the profile, its
PSD against the ISO class bands and the posts' displacement. Exit status: 0, 3 when a peak would exceed a limit,
2 on bad input (one line).
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rig_sim.formats import FormatWarning
from rig_sim.layout import POST_LABELS
from rig_sim.rig import preflight, road
from rig_sim.rig.description import ROAD_CLASSES, TestSpec, apply_overrides

if TYPE_CHECKING:  # imported where a road is read: rig.measured brings scipy.signal (~1 s of CPU), and every
    # `python -m rig_sim.cli` builds this subcommand's parser
    from rig_sim.rig import measured

START_DELAY = 0.5  # [s] at rest before the road, as the road test files have it


def add_parser(sub) -> argparse.ArgumentParser:
    """Register the ``road`` subcommand."""
    p = sub.add_parser("road", help="preview a measured road (CSV / OpenCRG): ISO 8608 class, PSD, post peaks "
                                    "against the rig limits", description=__doc__.split("\n\n")[0])
    p.add_argument("file", help="distance-domain CSV 'x [m], left [m], right [m] (, v [m/s])' or OpenCRG .crg")
    p.add_argument("--speed", type=float, default=TestSpec.speed, help="vehicle speed [m/s] when the file has no "
                                                                        "speed column")
    p.add_argument("--duration", type=float, default=None, help="test length [s] (default: the whole road)")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (wheelbase, tracks; default the Logan)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="rig parameter or test field (tyre_contact_length=0.15, road_tracks=left, taper=1, ...)")
    p.add_argument("--plot", default=None, metavar="PNG", help="write profile, PSD vs ISO bands and post motion")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_road)
    return p


def road_spec(path: str, profile: measured.RoadProfile, speed: float, duration: float | None,
              sets: list[str]) -> TestSpec:
    """The ``profile: measured`` test of ``path``: ``duration`` [s], or ``START_DELAY`` plus the time the front
    axle takes to the end of the profile (the rear axle is a wheelbase behind: it never leaves the road)."""
    spec = apply_overrides(TestSpec(profile="measured", drive_file=str(path), speed=speed, start_delay=START_DELAY,
                                    duration=START_DELAY + 1.0, test_id="road_preview"), sets)
    if duration is None:
        from rig_sim.rig import measured

        drive = measured.travel_time(profile, spec.speed)
        duration = math.floor((spec.start_delay + drive) / spec.sample_period) * spec.sample_period
    return spec.replace(duration=duration)


@dataclass(frozen=True)
class RoadPreview:
    """What ``road`` shows: the profile, each track's ISO 8608 estimate, the test of the whole road, the vehicle,
    the pre-flight peaks and the file warnings."""

    file: str
    profile: measured.RoadProfile
    classes: list[measured.IsoEstimate]
    spec: TestSpec
    vehicle: object
    preflight: preflight.Preflight
    warnings: list[str]

    def to_dict(self) -> dict:
        """The printed figures as plain data (SI units), ``--json``."""
        prof, pf = self.profile, self.preflight
        speed = ({"constant": self.spec.speed} if prof.speed is None else
                 {"min": float(prof.speed.min()), "max": float(prof.speed.max())})
        return {
            "file": self.file, "length_m": prof.length, "step_m": prof.dx, "speed_m_s": speed,
            "tracks": [{"name": n, "iso_class": c.road_class, "gd_n0_m3": c.gd0, "fit_band_cycles_per_m": c.band,
                        "waviness": c.waviness} for n, c in zip(prof.track_names, self.classes)],
            "posts_track": [prof.track_names[i] for i in prof.post_track],
            "wheelbase_m": self.vehicle.wheelbase, "duration_s": self.spec.duration, "actuator": pf.actuator,
            "peaks": [{"post": p.post, "quantity": p.quantity, "unit": p.unit, "peak": p.peak, "t_s": p.t_peak,
                       "limit": p.limit, "percent_of_limit": 100.0 * p.margin} for p in pf.peaks],
            "ok": pf.ok, "verdict": pf.summary_line() if pf.ok else pf.breach_text(), "warnings": self.warnings,
        }


def preview(args: argparse.Namespace) -> RoadPreview:
    """Read the road, estimate its class, build its test and run the pre-flight (nothing moves)."""
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig import measured

    vehicle = load_vehicle(args.vehicle)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FormatWarning)
        probe = apply_overrides(TestSpec(), args.set).rig()
        profile = measured.load_profile(args.file, measured.vehicle_tracks(vehicle), probe.road_tracks)
        spec = road_spec(args.file, profile, args.speed, args.duration, args.set)
        pf = preflight.check(spec, vehicle)
    rig = spec.rig()
    classes = [measured.iso_class(z, profile.dx, rig.psd_n_min, rig.psd_n_max) for z in profile.z]
    texts = [str(w.message) for w in caught if issubclass(w.category, FormatWarning)]
    return RoadPreview(str(args.file), profile, classes, spec, vehicle, pf, texts)


def _print(info: dict) -> None:
    sp = info["speed_m_s"]
    speed = f"{sp['constant']:g} m/s" if "constant" in sp else f"{sp['min']:g}..{sp['max']:g} m/s (file)"
    print(f"road {info['file']}: {info['length_m']:.2f} m, step {1e3 * info['step_m']:.4g} mm, speed {speed}, "
          f"{info['duration_s']:.3f} s on the rig (wheelbase {info['wheelbase_m']} m)")
    for w in info["warnings"]:
        print(f"warning: {w}")
    for tr in info["tracks"]:
        lo, hi = tr["fit_band_cycles_per_m"]
        print(f"  track {tr['name']}: ISO 8608 class {tr['iso_class']} (Gd(n0) = {tr['gd_n0_m3']:.3g} m^3 at "
              f"n0 = 0.1 cycles/m, fit {lo:.3g}..{hi:.3g} cycles/m; waviness w = {tr['waviness']:.2f})")
    print(f"  posts {', '.join(POST_LABELS)} on " + ", ".join(info["posts_track"]))
    print(f"  {'post':<5}{'quantity':<14}{'peak':>12}{'limit':>12}{'% limit':>9}")
    for p in info["peaks"]:
        print(f"  {p['post']:<5}{p['quantity']:<14}{p['peak']:>10.4g} {p['unit']:<2}{p['limit']:>9.4g}"
              f" {p['unit']:<2}{p['percent_of_limit']:>7.0f}")
    print(("ok: " if info["ok"] else "LIMIT: ") + info["verdict"])


def plot(view: RoadPreview, path: str) -> None:
    """Profile, PSD against the ISO 8608 class bands, posts' commanded displacement: one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rig_sim.rig.profiles import command_track

    prof, classes = view.profile, view.classes
    fig, ax = plt.subplots(3, 1, figsize=(9, 10))
    for name, z in zip(prof.track_names, prof.z):
        ax[0].plot(prof.x, 1e3 * z, lw=0.7, label=name)
    ax[0].set(xlabel="distance x [m]", ylabel="elevation [mm]", title=f"measured road {view.file}")
    ax[0].legend()
    n = np.logspace(-2, math.log10(3.0), 50)
    shape = (n / road.ISO_N0) ** -2.0
    for k, letter in enumerate(ROAD_CLASSES):  # each class's band: its geometric mean Gd(n0) /2 .. x2
        mean = road.iso_gd0(letter)
        ax[1].fill_between(n, mean / 2 * shape, mean * 2 * shape, color="0.9" if k % 2 else "0.8", lw=0)
        ax[1].text(n[-1], mean * shape[-1], f" {letter}", fontsize=8, va="center")
    ax[1].set_xlim(n[0], 2 * n[-1])
    ax[1].set_ylim(road.iso_gd0(ROAD_CLASSES[0]) * (n[-1] / road.ISO_N0) ** -2 / 10,
                   road.iso_gd0(ROAD_CLASSES[-1]) * 10)
    for name, c in zip(prof.track_names, classes):
        m = c.n > 0
        ax[1].loglog(c.n[m], c.psd[m], lw=0.8, label=f"{name}: class {c.road_class}")
    ax[1].set(xlabel="spatial frequency n [cycles/m]", ylabel="Gd(n) [m^3]", title="PSD and ISO 8608 classes")
    ax[1].legend()
    track = command_track(view.spec, view.vehicle)
    for i, post in enumerate(track.posts):
        ax[2].plot(track.t, 1e3 * track.displacement[i], lw=0.7, label=post)
    ax[2].set(xlabel="t [s]", ylabel="post command [mm]", title="posts")
    ax[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def cmd_road(args: argparse.Namespace) -> int:
    """Run ``road``: print (or ``--json``), optionally plot; 3 if a limit would be exceeded."""
    view = preview(args)
    if args.plot:
        plot(view, args.plot)
    info = view.to_dict()
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print(info)
    return 0 if info["ok"] else 3
