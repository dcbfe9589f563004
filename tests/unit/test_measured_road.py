"""Measured roads (rig_sim.rig.measured, ``profile: measured``): an OpenCRG road made with pyopencrg and the
distance-domain CSV of the same profile drive the same posts; the ISO 8608 class estimated is the one generated;
the wheelbase delay and a speed profile are sample-exact on a single bump; bad files are one-line errors."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pyopencrg
import pytest

from rig_sim.errors import ParameterError
from rig_sim.formats import FormatWarning
from rig_sim.model.params import load_vehicle
from rig_sim.rig import measured, road
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track

DX = 0.05  # road step [m]
DT = 1e-3  # rig sample period [s]


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(None)


def iso_profile(road_class: str, length: float, seed: int, dx: float = DX) -> tuple[np.ndarray, np.ndarray]:
    """x [m], left and right tracks (2, m) [m] of an ISO 8608 road of ``road_class`` generated in the distance
    domain (the iso_psd generator at 1 m/s: tau is x)."""
    x = np.arange(round(length / dx) + 1) * dx
    z, _, _ = road.psd_road(x, road_class, 1.0, 0.0, 0.5, np.random.default_rng(seed))
    return x, z[:2]


def write_csv(path, x, tracks, names=("left", "right"), unit="m", speed=None):
    cols = [x, *tracks]
    head = ["x [m]"] + [f"{n} [{unit}]" for n in names]
    if speed is not None:
        cols.append(speed)
        head.append("v [m/s]")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(head), comments="", fmt="%.17g")
    return path


def write_crg(path, x, left, right, vehicle, fmt="KDBI"):
    """A CRG road whose long sections at +-track/2 (both axles) are the left / right tracks."""
    tf, tr = vehicle.track_front / 2, vehicle.track_rear / 2
    v = np.array([-1.0, -tf, -tr, 0.0, tr, tf, 1.0])
    mid = 0.5 * (left + right)
    z = np.column_stack([right, right, right, mid, left, left, left])
    pyopencrg.CrgRoad(z, u_inc=float(x[1] - x[0]), v=v).save(str(path), fmt=fmt)
    return path


def spec_for(path, speed=15.0, duration=4.0, **rig) -> TestSpec:
    params = {"taper": 0.5, **rig}
    return TestSpec(profile="measured", drive_file=str(path), speed=speed, duration=duration, start_delay=0.5,
                    sample_period=DT, parameters_yaml="".join(f"{k}: {v}\n" for k, v in params.items()))


def servo_posts(track, spec):
    """Measured post displacement (4, n) [m] of the rig's servo on the commanded track."""
    bank = ActuatorBank(ActuatorLimits.from_rig(spec.rig()), ServoParams.from_rig(spec.rig(), spec.sample_period))
    block = bank.step_block(track.displacement, track.velocity, track.acceleration)
    assert block.fault is None
    return block.displacement


def test_crg_and_csv_of_the_same_profile_give_the_same_post_motion(tmp_path, vehicle):
    x, (left, right) = iso_profile("C", 80.0, seed=4)
    crg = write_crg(tmp_path / "road.crg", x, left, right, vehicle)
    csv = write_csv(tmp_path / "road.csv", x, (left, right))
    runs = []
    for f in (crg, csv):
        spec = spec_for(f)
        track = command_track(spec, vehicle)
        runs.append((track, servo_posts(track, spec)))
    (t_crg, y_crg), (t_csv, y_csv) = runs
    assert np.max(np.abs(y_crg)) > 5e-3  # a real road moves the posts by millimetres
    assert np.max(np.abs(y_crg - y_csv)) <= 1e-9
    assert np.max(np.abs(t_crg.velocity - t_csv.velocity)) <= 1e-9
    # left and right posts follow different tracks, the rear the front one wheelbase later
    assert np.max(np.abs(y_crg[0] - y_crg[1])) > 1e-3
    t, k = t_crg.t, np.arange(1500, 4000)
    front_later = np.interp(t[k] - vehicle.wheelbase / 15.0, t, t_crg.displacement[0])
    assert np.max(np.abs(t_crg.displacement[2, k] - front_later)) < 2e-5


def test_crg_slope_and_banking_are_not_post_motion(tmp_path, vehicle):
    x, (left, right) = iso_profile("C", 60.0, seed=6)
    flat = measured.load_profile(write_crg(tmp_path / "flat.crg", x, left, right, vehicle),
                                 measured.vehicle_tracks(vehicle))
    tf, tr = vehicle.track_front / 2, vehicle.track_rear / 2
    grid = np.column_stack([right, right, right, 0.5 * (left + right), left, left, left])
    pyopencrg.CrgRoad(grid, u_inc=DX, v=np.array([-1.0, -tf, -tr, 0.0, tr, tf, 1.0]), slope=0.05,
                      banking=0.02).save(str(tmp_path / "hill.crg"), fmt="KDBI")
    hill = measured.load_profile(tmp_path / "hill.crg", measured.vehicle_tracks(vehicle))
    assert np.array_equal(hill.z, flat.z)  # a 5 % grade would be 3 m of stroke over 60 m


@pytest.mark.parametrize("road_class", ["B", "C", "D"])
def test_estimated_iso_class_is_the_generated_one(road_class, tmp_path, vehicle):
    x, (left, right) = iso_profile(road_class, 400.0, seed=11)
    prof = measured.load_profile(write_crg(tmp_path / "r.crg", x, left, right, vehicle),
                                 measured.vehicle_tracks(vehicle))
    est = measured.iso_class(prof.z[0], prof.dx)
    assert est.road_class == road_class
    # the fit is close to the generated Gd(n0), far inside the class (its limits are x2 and /2)
    assert abs(math.log(est.gd0 / road.iso_gd0(road_class))) < math.log(1.3)
    assert abs(est.waviness - 2.0) < 0.15  # the generator's (n / n0)^-2


def bump_road(tmp_path, xb=15.0, length=60.0, speed=None, name="bump.csv"):
    """One raised-cosine bump 10 mm high, 0.5 m long, centred at ``xb`` [m]."""
    x = np.arange(round(length / DX) + 1) * DX
    z = np.where(np.abs(x - xb) < 0.25, 0.005 * (1 + np.cos(2 * np.pi * (x - xb) / 0.5)), 0.0)
    return write_csv(tmp_path / name, x, (z,), names=("z",), speed=speed(x) if speed else None)


@pytest.mark.parametrize("wheelbase", [None, 3.1])
def test_wheelbase_delay_is_sample_exact_on_a_bump(tmp_path, vehicle, wheelbase):
    veh = vehicle if wheelbase is None else dataclasses.replace(vehicle, wheelbase=wheelbase)
    xb, v = 15.0, 15.0
    track = command_track(spec_for(bump_road(tmp_path, xb), speed=v, taper=0.0), veh)
    peaks = np.argmax(track.displacement, axis=1)
    front = round((0.5 + xb / v) / DT)
    rear = round((0.5 + (xb + veh.wheelbase) / v) / DT)
    assert peaks.tolist() == [front, front, rear, rear]


def test_speed_profile_is_sample_exact_on_a_bump(tmp_path, vehicle):
    v0, a = 10.0, 0.2  # v(x) = v0 + a x [m/s], linear in distance
    xb = 12.0
    track = command_track(spec_for(bump_road(tmp_path, xb, speed=lambda x: v0 + a * x), taper=0.0), vehicle)

    def hit(x):  # tau(x) = int dx / v = ln(v(x) / v0) / a
        return 0.5 + math.log((v0 + a * x) / v0) / a

    peaks = np.argmax(track.displacement, axis=1)
    assert peaks.tolist() == [round(hit(xb) / DT)] * 2 + [round(hit(xb + vehicle.wheelbase) / DT)] * 2


def test_distance_of_time_is_the_exact_inverse_along_a_linear_speed_profile():
    x = np.arange(0, 100.0 + 1e-9, 0.5)
    v0, a = 8.0, 0.1
    tau = np.linspace(-0.2, 6.0, 777)
    s, v, acc = measured.distance_of_time(tau, x, v0 + a * x)
    tt = np.maximum(tau, 0.0)
    exact = v0 / a * np.expm1(a * tt)
    assert np.max(np.abs(np.where(tau >= 0, s - exact, 0.0))) < 1e-9
    assert np.max(np.abs(v - v0 * np.exp(a * tt))) < 1e-9
    assert np.max(np.abs(np.where(tau >= 0, acc - a * v0 * np.exp(a * tt), 0.0))) < 1e-9


def test_one_track_drives_all_posts_and_road_tracks_picks_a_side(tmp_path, vehicle):
    x, (left, right) = iso_profile("C", 80.0, seed=2)
    f = write_csv(tmp_path / "two.csv", x, (left, right))
    lr = command_track(spec_for(f), vehicle).displacement
    only_left = command_track(spec_for(f, road_tracks="left"), vehicle).displacement
    assert np.array_equal(only_left[0], lr[0]) and np.array_equal(only_left[1], lr[0])
    assert not np.allclose(lr[0], lr[1])


def test_tyre_enveloping_removes_the_contact_patch_wavelength():
    x = np.arange(0, 50.0, 0.005)
    patch = 41 * 0.005  # contact patch of 41 road samples [m]
    short = 0.002 * np.sin(2 * np.pi * x / patch)  # one wavelength per contact patch: averaged out
    long = 0.01 * np.sin(2 * np.pi * x / 10.0)  # gain sinc(patch / 10 m) = 0.99931
    out = measured.envelope_tyre(short + long, 0.005, patch)
    mid = slice(100, -100)
    assert np.max(np.abs(out - long)[mid]) < 1e-5
    assert np.max(np.abs(measured.envelope_tyre(short, 0.005, patch / 2))[mid]) > 1e-3  # half a patch: kept


def test_anti_alias_takes_out_what_the_rig_rate_cannot_carry():
    dx, v, dt = 0.001, 20.0, 1e-3  # rig samples every 20 mm: spatial Nyquist 25 cycles/m
    x = np.arange(0, 40.0, dx)
    fine = 0.001 * np.sin(2 * np.pi * 60.0 * x)  # 60 cycles/m: would alias
    kept = 0.01 * np.sin(2 * np.pi * 1.0 * x)
    out = measured.anti_alias(fine + kept, dx, v, dt)
    mid = slice(2000, -2000)
    assert np.max(np.abs(out - kept)[mid]) < 1e-5


# --------------------------------------------------------------------------------------------- bad input
def one_line(exc: Exception) -> str:
    text = str(exc)
    assert "\n" not in text
    return text


def test_negative_distance_step_is_a_one_line_error(tmp_path):
    f = tmp_path / "neg.csv"
    f.write_text("x [m],z [m]\n0,0\n0.05,0.001\n0.04,0.002\n0.1,0\n")
    with pytest.raises(ParameterError) as e:
        measured.load_profile(f)
    assert "data row 3" in one_line(e.value) and "strictly increasing distance" in str(e.value)


def test_crg_with_nan_cells_on_a_wheel_path_is_a_one_line_error(tmp_path, vehicle):
    x, (left, right) = iso_profile("C", 30.0, seed=1)
    left = left.copy()
    left[200] = np.nan
    f = write_crg(tmp_path / "nan.crg", x, left, right, vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pyopencrg's own check warns about the NaN too
        with pytest.raises(ParameterError) as e:
            measured.load_profile(f, measured.vehicle_tracks(vehicle))
    assert "NaN cells" in one_line(e.value) and "u = 10 m" in str(e.value)


def test_crg_nan_cells_off_the_wheel_paths_are_a_one_line_warning(tmp_path, vehicle):
    x, (left, right) = iso_profile("C", 30.0, seed=1)
    f = write_crg(tmp_path / "hole.crg", x, left, right, vehicle)
    road_ = pyopencrg.read(str(f))
    z = np.array(road_.z)
    z[200, 3] = np.nan  # the centre line, between the wheel paths
    pyopencrg.CrgRoad(z, u_inc=DX, v=road_.v).save(str(f), fmt="KDBI")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prof = measured.load_profile(f, measured.vehicle_tracks(vehicle))
    assert np.array_equal(prof.z[0], left) and np.array_equal(prof.z[1], right)
    texts = [str(w.message) for w in caught if issubclass(w.category, FormatWarning)]
    assert texts and all("\n" not in t for t in texts) and any("NaN" in t for t in texts)


def test_profile_shorter_than_the_test_is_a_one_line_error(tmp_path, vehicle):
    with pytest.raises(ParameterError) as e:
        command_track(spec_for(bump_road(tmp_path, length=30.0), speed=15.0, duration=4.0), vehicle)
    assert "30 m long" in one_line(e.value) and ">= 52.5 m" in str(e.value)


def test_unit_missing_or_unknown_is_a_one_line_error(tmp_path):
    (tmp_path / "a.csv").write_text("x [m],z\n0,0\n1,0\n2,0\n")
    (tmp_path / "b.csv").write_text("x [m],z [furlong]\n0,0\n1,0\n2,0\n")
    for name, text in (("a.csv", "header column 2"), ("b.csv", "furlong")):
        with pytest.raises(ParameterError) as e:
            measured.load_profile(tmp_path / name)
        assert text in one_line(e.value)


def test_millimetres_and_kmh_are_converted_to_si(tmp_path, vehicle):
    x = np.arange(0, 80.0, DX)
    z = 0.004 * np.sin(2 * np.pi * x / 7.0)
    (tmp_path / "mm.csv").write_text("x [m],z [mm],speed [km/h]\n" + "\n".join(
        f"{float(a)!r},{float(b) * 1e3!r},54" for a, b in zip(x, z)) + "\n")
    prof = measured.load_profile(tmp_path / "mm.csv")
    assert np.allclose(prof.z[0], z, rtol=0, atol=1e-15) and np.allclose(prof.speed, 15.0)


def test_cli_run_of_a_bad_road_exits_2_with_one_line(tmp_path, capsys):
    from rig_sim.apps.cli import main

    f = tmp_path / "neg.csv"
    f.write_text("x [m],z [m]\n0,0\n0.05,0.001\n0.04,0.002\n0.1,0\n")
    test = tmp_path / "t.yaml"
    test.write_text(f"profile: measured\nroad_file: {f}\nspeed: 10\nduration: 1\n")
    assert main(["run", "--test", str(test), "-o", str(tmp_path / "o"), "--no-summary"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "strictly increasing distance" in err
    assert not (tmp_path / "o").exists()  # refused before anything is written


# --------------------------------------------------------------------------------------------- road preview
def test_road_preview_prints_class_and_post_peaks_against_limits(tmp_path, vehicle, capsys):
    from rig_sim.apps.cli import main

    x, (left, right) = iso_profile("C", 200.0, seed=3)
    crg = write_crg(tmp_path / "c.crg", x, left, right, vehicle)
    assert main(["road", str(crg), "--speed", "15", "--json", "--plot", str(tmp_path / "r.png")]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [t["iso_class"] for t in info["tracks"]] == ["C"] * 4
    assert info["ok"] and len(info["peaks"]) == 12 and info["wheelbase_m"] == vehicle.wheelbase
    assert info["duration_s"] == pytest.approx(0.5 + 200.0 / 15.0, abs=DT)
    assert (tmp_path / "r.png").stat().st_size > 10_000
    assert main(["road", str(crg), "--speed", "40"]) == 3  # class C at 40 m/s: beyond 200 m/s^2
    assert "LIMIT: post" in capsys.readouterr().out


def test_road_preview_of_a_bad_file_is_one_line_exit_2(tmp_path, capsys):
    from rig_sim.apps.cli import main

    f = tmp_path / "neg.csv"
    f.write_text("x [m],z [m]\n0,0\n0.05,0.001\n0.04,0.002\n0.1,0\n")
    assert main(["road", str(f)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "strictly increasing distance" in err


def test_cli_run_of_a_measured_road_states_its_iso_class(tmp_path, vehicle, capsys):
    from rig_sim.apps.cli import main

    x, (left, right) = iso_profile("D", 120.0, seed=8)
    f = write_csv(tmp_path / "d.csv", x, (left, right))
    test = tmp_path / "d.yaml"
    test.write_text(f"profile: measured\nroad_file: {f.name}\nspeed: 8\nduration: 1\nmodel: corner\n")
    assert main(["run", "--test", str(test), "-o", str(tmp_path / "o"), "--no-summary"]) == 0
    err = capsys.readouterr().err
    assert "ISO 8608 class D (left), D (right)" in err and "120.0 m at 8 m/s" in err
