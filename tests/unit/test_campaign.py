"""Campaign pipeline: resumable and deterministic runs, R roads reproducible, failures and corrupt bags reported,
Dask == local pool, lean bags == full bags for the metrics, PCC table in the paper's Table 4 layout plus the
road-realisation tables. Small campaigns (N = 16, 2 s runs) so the suite stays fast."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from test_analysis_report import NoFigures

from analysis import paper as P
from analysis.campaign import (
    Campaign,
    CampaignError,
    Distribution,
    bag_finished,
    collect_metrics,
    design_matrix,
    load_campaign,
    run_campaign,
    run_id,
)

ROOT = Path(__file__).resolve().parents[2]
TABLE3_YAML = ROOT / "config" / "campaigns" / "paper_table3.yaml"


def small(n: int = 16, roads: int = 2, **over) -> Campaign:
    """The paper campaign, shrunk: n runs of 2 s (0.5 s transient) on ``roads`` roads, chunks of 8."""
    c = load_campaign(TABLE3_YAML, n=n, seed=7)
    doc = c.to_dict()
    doc["chunk"] = 8
    doc["roads"] = roads
    doc["test"] = {**doc["test"], "duration": 2.0}
    doc["analysis"]["transient"] = 0.5
    doc["bag"]["block_size"] = 500
    doc["bag"]["keep_bags"] = "all"
    for k, v in over.items():
        if k in ("record", "keep_bags"):
            doc["bag"][k] = v
        else:
            doc[k] = v
    return Campaign.from_dict(doc, "small", TABLE3_YAML.parent)


def messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log_time, payload bytes) of every message, plus the metadata records, of a bag."""
    with open(bag / f"{bag.name}_0.mcap", "rb") as fh:
        r = make_reader(fh)
        out = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in r.iter_messages(log_time_order=False)]
        out += [(f"meta:{md.name}", 0, repr(sorted(md.metadata.items())).encode()) for md in r.iter_metadata()
                if md.name != "rosbag2"]
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted 16-run x 2-road campaign (local pool, 2 workers) with its metrics (16 runs: the report's
    partial correlations of 8 inputs need at least 11)."""
    d = tmp_path_factory.mktemp("ref")
    r = run_campaign(small(), d, workers=2, progress=False)
    assert len(r.written) == 32 and not r.failures
    m = collect_metrics(d, workers=2, progress=False)
    assert not m.errors and len(m.rows) == 32
    return d


# ----------------------------------------------------------------------------------------------------------------------
def test_yaml_is_the_paper_protocol() -> None:
    c = load_campaign(TABLE3_YAML)
    names = {"A": "a", "B": "b", "C": "c"}
    assert {names.get(k, k): (d.min, d.max) for k, d in c.parameters.items()} == P.TABLE3
    assert all(d.dist == "uniform" for d in c.parameters.values())
    assert c.sampler == "lhs" and c.test["profile"] == "iso_shaping" and c.test["road_class"] == "C"
    spec = c.spec()
    assert spec.model == "corner" and c.n == 1000 and c.roads == 5
    assert c.transient == 3.0 and spec.duration - c.transient == 30.0  # 3 s transient, 30 s window
    assert spec.actuator == "ideal" and c.road_seeds() == [1, 2, 3, 4, 5]
    servo = load_campaign(ROOT / "config" / "campaigns" / "paper_table3_servo.yaml")
    assert servo.spec().actuator == "servo" and servo.parameters == c.parameters and servo.road_seeds() == [1, 2, 3,
                                                                                                          4, 5]
    s = load_campaign(ROOT / "config" / "campaigns" / "sobol.yaml")
    assert s.sampler == "saltelli" and s.parameters == c.parameters
    assert s.n_runs == s.n * (len(s.parameters) + 2)


def test_design_seeded_and_distributions() -> None:
    c = small(64)
    X1, X2 = design_matrix(c), design_matrix(c)
    assert np.array_equal(X1, X2) and X1.shape == (64, 8)
    for j, d in enumerate(c.parameters.values()):  # LHS: exactly one point per 1/n stratum
        u = (X1[:, j] - d.min) / (d.max - d.min)
        assert sorted(np.floor(u * 64).astype(int)) == list(range(64))
    u = np.linspace(0.01, 0.99, 99)
    tn = Distribution("x", "truncnormal", 1.0, 3.0, 2.0, 5.0)
    assert tn.ppf(u).min() >= 1.0 and tn.ppf(u).max() <= 3.0
    lu = Distribution("x", "loguniform", 1.0, 100.0)
    assert np.isclose(lu.ppf(np.array([0.5]))[0], 10.0)
    assert np.isclose(Distribution("x", "normal", mean=3.0, std=2.0).ppf(np.array([0.5]))[0], 3.0)
    with pytest.raises(CampaignError):
        Distribution.from_dict("x", {"dist": "normal", "mean": 1.0})
    with pytest.raises(CampaignError):
        Campaign.from_dict({**small().to_dict(), "sampler": "grid"})


@pytest.mark.slow
def test_resumed_campaign_equals_uninterrupted_bit_for_bit(reference: Path, tmp_path: Path) -> None:
    d = tmp_path / "resumed"
    c = small()
    # in this process (the reference ran on a local pool of 2: the result does not depend on the executor)
    r1 = run_campaign(c, d, workers=0, limit=11, progress=False)  # "interrupted" after 11 samples per road
    assert sorted(r1.written) == sorted((i, r) for i in range(11) for r in (0, 1))
    shutil.rmtree(d / "runs" / run_id(3, 1))  # a lost bag
    mc = d / "runs" / run_id(9, 0) / f"{run_id(9, 0)}_0.mcap"  # a bag killed before it closed: no footer
    mc.write_bytes(mc.read_bytes()[:-100])
    assert not bag_finished(mc.parent) and bag_finished(d / "runs" / run_id(8, 0))
    r2 = run_campaign(c, d, workers=0, progress=False)
    assert (3, 1) in r2.written and (9, 0) in r2.written and (15, 0) in r2.written and (2, 0) not in r2.written
    assert run_campaign(c, d, workers=0, progress=False).jobs_run == 0  # all finished: nothing simulated
    collect_metrics(d, workers=1, progress=False)
    assert (d / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    for i in range(16):
        for road in (0, 1):
            assert messages(d / "runs" / run_id(i, road)) == messages(reference / "runs" / run_id(i, road))
    with pytest.raises(CampaignError):  # another design into the same directory
        run_campaign(small(n=17), d, workers=0, progress=False)


def test_roads_reproducible_and_independent(tmp_path: Path) -> None:
    """Road r is the same realisation whatever R and whoever runs it; different roads differ (common random
    numbers within a road: every sample of road r sees the same road)."""
    c2, c3 = small(4, roads=2), small(4, roads=3)
    run_campaign(c2, tmp_path / "a", workers=0, progress=False)
    run_campaign(c3, tmp_path / "b", workers=0, progress=False)
    def runs_only(bag: Path) -> list:  # the rig_sim.campaign record names R and the fingerprint: not the run
        return [m for m in messages(bag) if m[0] != "meta:rig_sim.campaign"]

    for i in (0, 3):
        for road in (0, 1):
            assert runs_only(tmp_path / "a" / "runs" / run_id(i, road)) == runs_only(
                tmp_path / "b" / "runs" / run_id(i, road))
    ma = collect_metrics(tmp_path / "b", workers=0, progress=False)
    by = {(r["index"], r["road"]): r["metrics"]["rms_theta_rad"] for r in ma.rows}
    assert len({by[(0, r)] for r in range(3)}) == 3  # three roads, three different responses
    from analysis.reader import open_bag

    seeds = []
    for road in range(3):
        with open_bag(tmp_path / "b" / "runs" / run_id(0, road)) as bag:
            seeds.append(bag.test_description()["seed"])
    assert seeds == [1, 2, 3]


def test_lean_bags_give_the_full_bags_metrics(tmp_path: Path) -> None:
    """record: metrics writes only the metric channels (no FR/RL/RR copies of the corner) and gives bit-for-bit
    the metrics of record: full; keep_bags: K deletes the others after their metrics were read from them."""
    full = run_campaign(small(4, roads=1, record="full"), tmp_path / "full", workers=0, progress=False)
    lean = run_campaign(small(4, roads=1, record="metrics", keep_bags=2), tmp_path / "lean", workers=0,
                        progress=False)
    mf = collect_metrics(tmp_path / "full", workers=0, progress=False)
    ml = collect_metrics(tmp_path / "lean", workers=0, progress=False)
    assert [r["metrics"] for r in mf.rows] == [r["metrics"] for r in ml.rows]
    assert sorted(p.name for p in (tmp_path / "lean" / "runs").iterdir()) == [run_id(i) for i in range(2)]
    assert lean.bag_bytes < 0.5 * full.bag_bytes
    from analysis.reader import open_bag

    with open_bag(tmp_path / "lean" / "runs" / run_id(0)) as bag:
        st = bag.read("/suspension/state")
        assert "fl.theta" in st.fields and "fr.theta" not in st.fields and "fl.zu" not in st.fields
        assert st.fields["fl.theta"].size == 2001


def test_corrupt_bag_reported_by_name_rest_processed(tmp_path: Path) -> None:
    d = tmp_path / "c"
    assert len(run_campaign(small(8, roads=1), d, workers=0, progress=False).written) == 8  # in-process: fast
    mc = d / "runs" / run_id(5) / f"{run_id(5)}_0.mcap"
    data = bytearray(mc.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = b"\xff" * 64  # inside a compressed chunk: CRC / zstd failure
    mc.write_bytes(bytes(data))
    mc2 = d / "runs" / run_id(6) / f"{run_id(6)}_0.mcap"  # killed mid-chunk: truncated inside a chunk
    mc2.write_bytes(mc2.read_bytes()[: len(mc2.read_bytes()) // 2])
    (d / "runs" / run_id(2) / "metadata.yaml").unlink()  # tolerated: read from the MCAP file, with a warning
    logs: list[str] = []
    m = collect_metrics(d, workers=1, progress=False, log=logs.append, from_bags=True)
    assert [Path(p).name for p, _ in m.errors] == [run_id(5), run_id(6)]
    assert any(run_id(5) in s for s in logs) and any(run_id(6) in s for s in logs)
    assert any(run_id(2) in s and "metadata.yaml" in s for s in logs)
    assert [r["run_id"] for r in m.rows] == [run_id(i) for i in range(8) if i not in (5, 6)]
    with open(d / "metrics_errors.csv", encoding="utf-8") as fh:
        assert run_id(5) in fh.read()


def test_failed_samples_reported_with_parameters(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Impossible geometry and a real blow-up are reported with their exact parameters; the blown-up set is the
    engine's own fault (``on_fault="keep"``: ``BatchResult.faults``); the others unchanged."""
    import rig_sim.engine.run as engine

    c = small(16, roads=1)
    doc = c.to_dict()
    doc["parameters"]["B"] = {"dist": "uniform", "min": -0.2, "max": 0.37, "unit": "m"}  # B < 0: impossible
    c = Campaign.from_dict(doc, "bad", TABLE3_YAML.parent)
    X = design_matrix(c)
    bad_geom = {i for i in range(16) if X[i, c.names.index("B")] <= 0}
    assert bad_geom
    real = engine.run_batch
    blow = min(i for i in range(16) if i not in bad_geom)  # this sample's tyre made stiff: RK4 blows up
    blow_cs = X[blow, c.names.index("cs")]

    def fake(spec, items, vehicle=None, **kw):
        # kt 1e10 N/m on ~24 kg: omega * dt ~ 20 at 1 ms, far beyond RK4's stability limit (2.8)
        items = [p.replace(kt=1e10) if p.cs == blow_cs else p for p in items]
        return real(spec, items, vehicle, **kw)

    monkeypatch.setattr(engine, "run_batch", fake)
    logs: list[str] = []
    r = run_campaign(c, tmp_path / "f", workers=0, progress=False, log=logs.append)
    failed = {f.index: f for f in r.failures}
    assert set(failed) == bad_geom | {blow}
    assert sorted(i for i, _ in r.written) == sorted(set(range(16)) - set(failed))
    assert failed[blow].error == "SimulationError"
    assert all(failed[i].error == "ParameterError" for i in bad_geom)
    with open(tmp_path / "f" / "failures.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(x["index"]) for x in rows] == sorted(failed)
    for x in rows:
        assert float(x["B"]) == X[int(x["index"]), c.names.index("B")]  # exact parameters
    assert all(any(run_id(i) in s for s in logs) for i in failed)
    m = collect_metrics(tmp_path / "f", workers=1, progress=False)
    assert [r_["index"] for r_ in m.rows] == list(range(16))  # failed samples kept, in order, status failed
    assert {r_["index"] for r_ in m.rows if r_["status"] == "failed"} == set(failed)
    monkeypatch.setattr(engine, "run_batch", real)
    ok = min(set(range(16)) - set(failed))
    r3 = run_campaign(c, tmp_path / "g", workers=0, limit=ok + 1, progress=False)
    assert (ok, 0) in r3.written
    assert messages(tmp_path / "g" / "runs" / run_id(ok)) == messages(tmp_path / "f" / "runs" / run_id(ok))


@pytest.mark.slow
def test_dask_local_cluster_equals_local_pool(reference: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        r = run_campaign(small(), tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
        assert len(r.written) == 32 and not r.failures
        assert len(r.workers) == 2  # both Dask workers computed jobs
        collect_metrics(tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False, from_bags=True)
    assert (tmp_path / "dask" / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    for i in (0, 15):
        for road in (0, 1):
            assert messages(tmp_path / "dask" / "runs" / run_id(i, road)) == messages(
                reference / "runs" / run_id(i, road))


def test_metrics_params_csv_for_bags_without_metadata(tmp_path: Path) -> None:
    """A recording without rig_sim.sample / rig_sim.campaign records takes its parameters from --params."""
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag

    c = small()
    spec = c.spec()
    write_run_bag(run_test(spec, load_vehicle()), tmp_path / "runs" / "rec_a", 0, 500)  # every topic, no records
    (tmp_path / "params.csv").write_text("run_id,ks,cs\nrec_a,31000.5,2000.25\n", encoding="utf-8")
    m = collect_metrics(tmp_path, tmp_path / "params.csv", workers=1, transient=0.5, progress=False)
    assert not m.errors and len(m.rows) == 1
    row = m.rows[0]
    assert row["run_id"] == "rec_a" and row["params"] == {"ks": 31000.5, "cs": 2000.25}
    assert row["metrics"]["window_t0_s"] == pytest.approx(0.5) and row["metrics"]["rms_theta_rad"] > 0
    with open(tmp_path / "metrics.csv", newline="", encoding="utf-8") as fh:
        assert next(csv.reader(fh))[:7] == ["run_id", "index", "road", "status", "samples", "ks", "cs"]


@pytest.mark.slow
def test_report_pcc_table4_layout_and_road_tables(reference: Path, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from analysis import report
    from analysis.campaign_report import campaign_report

    d = tmp_path / "rep"
    shutil.copytree(reference, d)
    html = campaign_report(d, n_boot=50, log=lambda s: None)
    assert html.exists() and html.stat().st_size > 10_000
    with open(d / "report" / "tables" / "importance.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    # columns: the paper's input order (ks, a, b, c, cs, ms, mu, kt) with our names; rows: its outputs in order
    assert rows[0] == ["pearson", "ks", "A", "B", "C", "cs", "ms", "mu", "kt"]
    assert [r[0] for r in rows[1:6]] == [P.DEFAULT_OUTPUT_MAP[o] for o in P.OUTPUTS]
    assert rows[6][0].startswith("Overall")
    assert (d / "report" / "tables" / "paper_compare.csv").exists()
    with open(d / "report" / "tables" / "pcc_roads.csv", newline="", encoding="utf-8") as fh:
        road_rows = list(csv.DictReader(fh))
    assert len(road_rows) == 5 * 8  # every PCC cell
    for rr in road_rows:  # mean over the two roads, min <= mean <= max
        r1, r2 = float(rr["road 1"]), float(rr["road 2"])
        assert float(rr["mean PCC"]) == pytest.approx((r1 + r2) / 2)
        assert float(rr["min"]) == min(r1, r2) and float(rr["max"]) == max(r1, r2)
    assert (d / "report" / "tables" / "overall_roads.csv").exists()
    assert (d / "report" / "tables" / "paper_compare_roads.csv").exists()
    assert "road realisations" in html.read_text(encoding="utf-8")
    # a variant campaign's difference per cell (here the campaign against itself: every difference 0); its tables
    # only: the figures, drawn above, are not drawn again
    monkeypatch.setattr(report, "F", NoFigures())
    campaign_report(d, n_boot=50, log=lambda s: None, variant_dir=reference)
    with open(d / "report" / "tables" / "variant_compare.csv", newline="", encoding="utf-8") as fh:
        var = list(csv.DictReader(fh))
    assert len(var) == 40 and all(float(v["difference"]) == 0.0 for v in var)
