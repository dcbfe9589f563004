"""The one-test summary (analysis.summary) on bags written by the batch engine, checked against the model.

The analysis reads only the bag; these tests compare what it finds with the linearised model
(``rig_sim.cli modes``) and with the time series themselves (Parseval, step values).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from analysis import spectra as SP
from analysis.cli import main as analysis_main
from analysis.summary import summarize
from analysis.summary import write as summary_write
from rig_sim.apps.cli import modes_table
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.recording import write_run_bag
from rig_sim.rig.description import apply_overrides, load_test


def _bag(tmp: Path, test: str, sets: list[str], name: str) -> Path:
    spec = apply_overrides(load_test(config_dir() / "tests" / test), sets)
    return write_run_bag(run_test(spec, load_vehicle(None)), tmp / name, start_ns=1_700_000_000_000_000_000)


@pytest.fixture(scope="module")
def sweep_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # heave log sweep 0.5 -> 20 Hz over 60 s, 2 mm (config/tests/sweep.yaml, longer)
    return _bag(tmp_path_factory.mktemp("sweep"), "sweep.yaml", ["duration=60"], "sweep")


@pytest.fixture(scope="module")
def sweep_summary(sweep_bag: Path):
    return summarize(sweep_bag)


@pytest.fixture(scope="module")
def step_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _bag(tmp_path_factory.mktemp("step"), "step.yaml", [], "step")  # the 5 s default step test


@pytest.fixture(scope="module")
def step_summary(step_bag: Path):
    return summarize(step_bag)


@pytest.fixture(scope="module")
def step_cli(step_bag: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, Path]:
    """``python -m analysis summary STEP_BAG -o DIR`` through analysis.cli.main in this process (the command's own
    process is test_readme_commands'): exit code, stdout, the page it names."""
    out = tmp_path_factory.mktemp("step_cli") / "o"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = analysis_main(["summary", str(step_bag), "-o", str(out)])
    return rc, buf.getvalue(), out / "summary.html"


@pytest.fixture(scope="module")
def model_fn() -> dict[str, float]:
    rows = modes_table(load_vehicle(None))["full_vehicle"]
    return {r["dominant"] + f"@{r['fn_hz']:.3f}": r["fn_hz"] for r in rows}


def _nearest(fn: float, model: dict[str, float]) -> tuple[float, float]:
    m = min(model.values(), key=lambda v: abs(v - fn))
    return m, abs(fn - m) / m


def test_sweep_resonances_within_2_percent_of_the_model_modes(sweep_summary, model_fn: dict[str, float]) -> None:
    s = sweep_summary
    res = {(r["path"], r["label"]): r for r in s.resonances}
    modes = sorted(model_fn.values())
    front_body, rear_body = modes[0], modes[2]  # 1.22 Hz (theta_FL-dominated), 1.43 Hz (z-dominated)
    front_hop = max(v for v in modes if v < 20)  # 16.0 Hz
    strut = res[("post FL -> strut top FL (acc_strut_fl)", "body")]
    shock = res[("post RL -> shock top RL (acc_shock_rl)", "body")]
    hub = res[("post FL -> hub FL (acc_hub_fl)", "wheel hop")]
    assert abs(strut["fn"] - front_body) / front_body < 0.02, (strut, front_body)
    assert abs(shock["fn"] - rear_body) / rear_body < 0.02, (shock, rear_body)
    assert abs(hub["fn"] - front_hop) / front_hop < 0.02, (hub, front_hop)
    # body accelerometers: both body modes, each within 2 % of a model mode
    for path in ("post FL -> body CG (acc_cg)", "post FL -> seat (acc_seat)"):
        found = sorted(r["fn"] for (p, _), r in res.items() if p == path)
        assert len(found) == 2, (path, found)
        for fn, target in zip(found, (front_body, rear_body), strict=True):
            assert abs(fn - target) / target < 0.02, (path, fn, target)
    # every marked resonance is a model mode within 2 %, and |H| really peaks near it (below fn: damping)
    for r in s.resonances:
        _, err = _nearest(r["fn"], model_fn)
        assert err < 0.02, r
        assert 0.8 * r["fn"] < r["f_peak"] < 1.05 * r["fn"], r
        assert r["coherence"] > 0.9
    # damping from the fit: the model's (0.159 front body, 0.209 wheel hop) within 0.02
    assert abs(strut["zeta"] - 0.157) < 0.02 and abs(hub["zeta"] - 0.209) < 0.02


def test_transmissibility_near_one_at_low_frequency_and_falls_above_the_wheel_hop(sweep_summary) -> None:
    s = sweep_summary
    fr = s.arrays["frf"]["post FL -> body CG (acc_cg)"]
    lo = fr.valid & (fr.f > 0.55) & (fr.f < 0.6)
    assert lo.any()
    # below the body modes the body follows the posts, a little amplified: a 1.22 Hz mode with zeta 0.16 gives
    # |T| = 1.27 at 0.57 Hz
    assert np.all((fr.magnitude[lo] > 1.1) & (fr.magnitude[lo] < 1.4)), fr.magnitude[lo]
    hi = fr.valid & (fr.f > 17) & (fr.f < 19)
    assert np.all(fr.magnitude[hi] < 0.1)  # isolated above the wheel hop


def test_psd_integral_equals_variance_parseval(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Parseval holds for a record of any length (spectra.psd pads it so that every sample has the same window
    # weight): 10 s, longer than one 8 s Welch segment, so that several overlapping segments are averaged
    bag = _bag(tmp_path, "iso_road.yaml", ["duration=10"], "road")
    s = summarize(bag)
    monkeypatch.setattr(summary_write, "all_figures", lambda s: {})  # psd.csv is checked here, not the figures
    page = summary_write.save_summary(s, tmp_path / "out")
    with (page.parent / "psd.csv").open() as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    f = data[:, 0]
    sensors = s.arrays["streams"]["/suspension/sensors"].fields
    posts = s.arrays["streams"]["/rig/actuator_state"].fields
    series = {"post FL displacement": posts["fl.displacement"], "acc_cg": sensors["acc_cg"],
              "acc_seat": sensors["acc_seat"], "acc_hub_fl": sensors["acc_hub_fl"],
              "disp_strut_fl": sensors["disp_strut_fl"]}
    checked = 0
    for j, name in enumerate(header[1:], start=1):
        label = name.split(" [")[0]
        if label not in series:
            continue
        x = series[label]
        integral = np.sum(data[:, j]) * (f[1] - f[0])  # the rectangle rule: the discrete Parseval sum
        var = np.var(x)
        assert abs(integral - var) / var < 0.01, (label, integral, var)
        checked += 1
    assert checked == 5


def test_a_response_that_never_moves_has_no_transmissibility(tmp_path: Path) -> None:
    """The corner model has no body pitch or roll (every corner is the one corner): those paths are left out,
    with no 0/0 warning from the coherence."""
    import warnings

    bag = _bag(tmp_path, "iso_road.yaml", ["model=corner", "duration=4"], "corner")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = summarize(bag)
    labels = list(s.arrays["frf"])
    assert "post FL -> body CG (acc_cg)" in labels and s.arrays["frf"]["post FL -> body CG (acc_cg)"].valid.any()
    assert not [k for k in labels if "pitch" in k or "roll" in k], labels


def test_psd_of_a_sine_has_its_power_at_the_sine() -> None:
    fs, n = 1000.0, 60_000
    t = np.arange(n) / fs
    x = 0.003 * np.sin(2 * np.pi * 2.5 * t)
    f, p = SP.psd(x, fs)
    assert abs(f[np.argmax(p)] - 2.5) < 0.13
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(0.003**2 / 2, rel=0.01)


def test_step_metrics_against_the_commanded_value(step_summary, model_fn: dict[str, float]) -> None:
    s = step_summary
    by = {r["response"]: r for r in s.step}
    spec = load_test(config_dir() / "tests" / "step.yaml")
    post = by["post FL displacement"]
    assert post["target"] - post["initial"] == pytest.approx(spec.amplitude)
    assert post["t_step"] == pytest.approx(spec.start_delay, abs=2e-3)
    assert abs(post["steady_error"]) < 0.01 and post["overshoot"] < 0.05  # the servo tracks the command
    body = by["body heave (CG)"]
    assert 0.05 < body["overshoot"] < 1.0  # an underdamped body (zeta ~ 0.2) overshoots
    assert abs(body["steady_error"]) < 0.02  # and settles on the commanded height
    assert body["rise_time"] > post["rise_time"]
    assert 1 / 1.43 < body["settling_time"] < 3.5  # longer than one body period, within the record
    # independently from the series: body overshoot = (max heave - command) / step
    st = s.arrays["streams"]["/suspension/state"].fields["heave"]
    assert body["overshoot"] == pytest.approx((st.max() - spec.amplitude) / spec.amplitude, rel=1e-9)
    # a step excites the modes too: every resonance identified from it is a model mode within 2 %
    assert len(s.resonances) >= 5
    for r in s.resonances:
        assert _nearest(r["fn"], model_fn)[1] < 0.02, r


def test_page_json_and_csv_contents(step_cli: tuple[int, str, Path], step_summary) -> None:
    page = step_cli[2]  # the files of `analysis summary` on the step bag, against the summary's own arrays
    d = json.loads((page.parent / "summary.json").read_text())
    chans = {c["channel"]: c for c in d["channels"]}
    assert len(chans) == 4 + 7 + 2 + 2 + 4
    assert chans["acc_seat"]["unit"] == "m/s^2" and chans["fl.displacement"]["unit"] == "m"
    assert chans["fl.theta"]["unit"] == "rad" and chans["disp_strut_fl"]["unit"] == "m"
    x = step_summary.arrays["streams"]["/suspension/sensors"].fields["acc_seat"]
    dev = x - x[0]
    assert chans["acc_seat"]["peak"] == pytest.approx(np.max(np.abs(dev)))
    assert chans["acc_seat"]["rms"] == pytest.approx(np.sqrt(np.mean(dev**2)))
    assert chans["acc_seat"]["crest_factor"] == pytest.approx(np.max(np.abs(dev)) / np.sqrt(np.mean(dev**2)))
    assert d["comfort"]["aw_rms_m_s2"] > 0 and d["comfort"]["band"] == SP.comfort_band(d["comfort"]["aw_rms_m_s2"])
    assert d["final_state"] == "finished" and d["fault"] is None
    text = page.read_text()
    assert "http://" not in text and "https://" not in text  # self-contained
    alts = re.findall(r'<img alt="([^"]*)"', text)
    assert len(alts) == 4 and all(len(a) > 40 and a != "figure" for a in alts)  # time, PSD, FRF, step
    for name in ("time.png", "psd.png", "frf.png", "step.png", "psd.csv", "transmissibility.csv"):
        assert (page.parent / name).stat().st_size > 1000


def test_fault_is_reported_with_its_reason(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bag = _bag(tmp_path, "sine.yaml", ["velocity_limit=0.05"], "fault")
    s = summarize(bag)
    d = s.to_dict()
    assert d["final_state"] == "fault"
    assert "velocity" in d["fault"]["reason"] and d["fault"]["limit"] == "velocity"
    # the page's status line is checked here; a faulted record's figures: test_an_aborted_run_carries_a_caveat
    monkeypatch.setattr(summary_write, "all_figures", lambda s: {})
    page = summary_write.save_summary(s, tmp_path / "out")
    assert "FAULT: " in page.read_text()


def test_comfort_bands_iso2631_annex_c() -> None:
    assert SP.comfort_band(0.2) == "not uncomfortable"
    assert SP.comfort_band(0.55) == "a little uncomfortable / fairly uncomfortable"
    assert SP.comfort_band(3.0) == "extremely uncomfortable"


def test_cli_summary_and_bad_bag(tmp_path: Path, step_cli: tuple[int, str, Path],
                                 capsys: pytest.CaptureFixture[str]) -> None:
    rc, stdout, page = step_cli
    assert rc == 0
    assert f"summary: {page}" in stdout and page.exists()
    assert "acc_seat" in stdout and "m/s^2" in stdout
    assert not re.search(r"(?m)^\s*\|", stdout) and "---" not in stdout  # aligned text, no markdown table
    assert analysis_main(["summary", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "no such bag" in err and len(err.strip().splitlines()) == 1


def test_batch_writes_the_summary_unless_told_not_to(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rig_sim.apps.batch import main

    # whether batch writes the page is checked here; the page's figures: test_page_json_and_csv_contents
    monkeypatch.setattr(summary_write, "all_figures", lambda s: {})
    assert main(["--test", str(config_dir() / "tests" / "step.yaml"), "--set", "duration=2", "-o",
                 str(tmp_path / "b")]) == 0
    assert (tmp_path / "b_summary" / "summary.html").exists()
    assert main(["--test", str(config_dir() / "tests" / "step.yaml"), "--set", "duration=2", "-o",
                 str(tmp_path / "c"), "--no-summary"]) == 0
    assert not (tmp_path / "c_summary").exists()


def test_modes_named_by_shape_heave_below_pitch_below_wheel_hop(sweep_summary, model_fn: dict[str, float]) -> None:
    modes = sweep_summary.modes
    names = [m["name"] for m in modes]
    assert names == ["heave", "pitch", "wheel hop RL, RR", "wheel hop FL, FR"], names
    fn = {m["name"]: m["fn"] for m in modes}
    assert fn["heave"] < fn["pitch"] < fn["wheel hop RL, RR"] < fn["wheel hop FL, FR"]
    for m in modes:  # each a mode of the linearised model within 2 %, its largest component names it
        assert _nearest(m["fn"], model_fn)[1] < 0.02, m
        c = m["components"]
        wheel = m["name"].startswith("wheel hop")
        keys = [f"wheel hop {w}" for w in m["name"].removeprefix("wheel hop ").split(", ")] if wheel else [m["name"]]
        assert max(c, key=c.get) in keys, m
    # every path's resonance carries its mode's name, not "body 1 / body 2"; a mode is named once in the page
    assert {r["mode"] for r in sweep_summary.resonances} <= set(names)


def _expand(bag: Path, topic: str, gets: dict[str, Callable[[Any], Any]]) -> dict[str, np.ndarray]:
    """name -> one array field of every block message of ``topic`` concatenated, decoded by rosbags (not our reader)
    with the types from the schemas stored in the bag; every field in one pass over the file."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[np.ndarray]] = {k: [] for k in gets}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        assert conns, topic
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            for k, get in gets.items():
                out[k].append(np.asarray(get(msg), dtype=float))
    return {k: np.concatenate(v) for k, v in out.items()}


def test_tyre_dynamic_load_equals_an_independent_computation_from_the_bag(sweep_bag: Path, sweep_summary) -> None:
    import yaml

    car = yaml.safe_load((config_dir() / "vehicles" / "logan.yaml").read_text())
    b = car["body"]
    weight, rear = b["mass"]["value"] * b["gravity"]["value"], b["cg_x"]["value"] / b["wheelbase"]["value"]
    rows = {r["corner"]: r for r in sweep_summary.tyre}
    assert list(rows) == ["FL", "FR", "RL", "RR"]
    corners = ("fl", "fr", "rl", "rr")
    posts = _expand(sweep_bag, "/rig/actuator_state", {c: lambda m, c=c: getattr(m, c).displacement for c in corners})
    wheels = _expand(sweep_bag, "/suspension/state", {c: lambda m, c=c: getattr(m, c).zu for c in corners})
    for c in corners:
        post, wheel = posts[c], wheels[c]
        kt = car["rear" if c[0] == "r" else "front"]["kt"]["value"]
        f_dyn = kt * (post - wheel)
        track = b["track_rear" if c[0] == "r" else "track_front"]["value"]
        static = weight * (rear if c[0] == "r" else 1 - rear) * (0.5 + (1 if c[1] == "l" else -1) * b["cg_y"]["value"]
                                                                / track)
        r = rows[c.upper()]
        assert r["static_n"] == pytest.approx(static, rel=1e-12)
        assert r["rms_n"] == pytest.approx(np.sqrt(np.mean(f_dyn**2)), rel=1e-9)
        assert r["peak_n"] == pytest.approx(np.max(np.abs(f_dyn)), rel=1e-9)
        assert r["rms_ratio"] == pytest.approx(r["rms_n"] / static, rel=1e-12)
        assert r["min_total_n"] == pytest.approx(static + f_dyn.min(), rel=1e-9) and r["no_load_s"] == 0.0
    # physics: the rear corners carry less static load (CG ahead of mid-wheelbase), so the same road at the tyre
    # unloads them relatively more
    assert rows["RL"]["rms_ratio"] > rows["FL"]["rms_ratio"]


def test_frf_mode_labels_never_overlap(sweep_summary) -> None:
    from analysis.summary.figures import frf_axes

    fig = frf_axes(sweep_summary)
    renderer = fig.canvas.get_renderer()
    texts = [t for t in fig.axes[0].texts if t.get_text().strip()]
    assert sorted(t.get_text().strip().rsplit(" ", 2)[0] for t in texts) == sorted(m["name"]
                                                                                  for m in sweep_summary.modes)
    boxes = [t.get_window_extent(renderer) for t in texts]
    assert not [(i, j) for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]
    figure_box = fig.bbox
    assert all(figure_box.x0 <= b.x0 and b.x1 <= figure_box.x1 for b in boxes)  # none cut off at the edge


def test_step_page_table_has_its_fields_units_iso_time_and_no_negative_zero(
        step_summary, step_cli: tuple[int, str, Path]) -> None:
    s = step_summary
    rows = {r[0]: r for r in s.test_rows}
    assert rows["amplitude"][2] == "m" and rows["duration"][1:] == ["5", "s"]
    for absent in ("frequency", "frequency_end", "road_class", "speed", "sweep_type", "coherence"):
        assert absent not in rows, absent
    assert rows["start (sample 0)"][1] == "2023-11-14T22:13:20.000Z"
    text = step_cli[2].read_text()
    cells = re.findall(r"<td>([^<]*)</td>", text)
    assert not [c for c in cells if re.fullmatch(r"-0(\.0*)?(e[+-]?0+)?", c)] and "None" not in text
    assert "{'" not in text and "body 1" not in text


def test_an_aborted_run_carries_a_caveat(tmp_path: Path) -> None:
    spec = apply_overrides(load_test(config_dir() / "tests" / "sine.yaml"), ["amplitude=0.5"])
    bag = write_run_bag(run_test(spec, load_vehicle(None)), tmp_path / "aborted", start_ns=1_700_000_000_000_000_000)
    s = summarize(bag)
    assert s.final_state == "fault" and s.duration_s < 1.0
    assert any("of 10 s planned (status fault)" in n for n in s.notes)
    assert any("comfort value is over 0.7 s" in n for n in s.notes)
    assert "describe only what ran" in summary_write.save_summary(s, tmp_path / "out").read_text()
