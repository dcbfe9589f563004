"""One rig per domain, live: a second rig refuses to start while another runs a test, two rigs
that get one StartTest together run it once, and the recorder's bag holds one rig's test only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

SINE = {"profile": "sine", "amplitude": 0.005, "frequency": 2.0, "start_delay": 0.0}


def _bag_rigs(bag: Path) -> tuple[set[str], set[str], set[str], dict[str, np.ndarray]]:
    """(test ids of the descriptions, rig ids of the descriptions, rig ids of the statuses about a test, sample
    indices per stream)."""
    from analysis.reader import open_bag
    from rig_sim.nodes import nodeutil

    with open_bag(bag) as b:
        descs = [r.msg for r in b.read_messages(["/rig/test"])]
        statuses = [r.msg for r in b.read_messages(["/rig/status"])]
        frames = {str(s["header"]["frame_id"]) for s in statuses if s["test_id"]}
        idx = {}
        for topic in [t for t in ("/rig/actuator_state", "/suspension/sensors") if t in b.topics]:
            blocks = [(int(r.msg["first_index"]), int(r.msg["count"])) for r in b.read_messages([topic])]
            idx[topic] = np.concatenate([np.arange(f, f + n) for f, n in blocks]) if blocks else np.zeros(0, int)
        idx["final"] = np.array([int(s["samples"]) for s in statuses if s["state_name"] in ("finished", "fault")])
    return ({str(d["test_id"]) for d in descs}, {nodeutil.rig_of_description(d["parameters_yaml"]) for d in descs},
            frames, idx)


def _log(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def test_a_second_rig_refuses_and_the_bag_holds_one_rigs_test(ros_node, tmp_path: Path) -> None:
    """Main: the second rig starts its test too (exit 0) and no node says a word about it."""
    from rig_interfaces.msg import RigStatus
    from rig_interfaces.srv import StopTest
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    bag = tmp_path / "bag"
    logs = {n: tmp_path / f"{n}.log" for n in ("suspension", "recorder", "rig_a", "rig_b")}
    procs = {"suspension": rosproc.start("suspension", {"exit_on_finish": True, "consumers": ["recorder"]},
                                         log=logs["suspension"]),
             "recorder": rosproc.start("recorder", {"output": str(bag), "stop_on_finish": True}, log=logs["recorder"])}
    try:
        procs["rig_a"] = rosproc.start("rig", {**SINE, "duration": 120.0, "test_id": "first", "autostart": True,
                                               "autostart_wait": 120.0, "consumers": ["suspension", "recorder"],
                                               "exit_on_finish": True}, log=logs["rig_a"])
        assert rosproc.spin_until(executor, lambda: any(s.test_id == "first" and s.state_name == "running"
                                                        for s in status), 180.0), _log(logs["rig_a"])[-2000:]
        procs["rig_b"] = rosproc.start("rig", {**SINE, "duration": 1.0, "test_id": "second", "autostart": True,
                                               "consumers": ["suspension"], "exit_on_finish": True}, log=logs["rig_b"])
        code_b = rosproc.wait_exit(procs["rig_b"], 60.0)
        rosproc.call(node, executor, StopTest, topics.SERVICE_STOP, StopTest.Request(reason="done"))  # or it ended
        codes = {n: rosproc.wait_exit(procs[n], 60.0) for n in ("rig_a", "recorder", "suspension")}
    finally:
        rosproc.stop_all(procs.values())
    log_b = _log(logs["rig_b"])
    assert code_b == 2 and "another rig is active in this domain" in log_b and "test first" in log_b, log_b[-2000:]
    assert codes == {"rig_a": 0, "recorder": 0, "suspension": 0}, {n: _log(p)[-1500:] for n, p in logs.items()}
    tests, desc_rigs, status_rigs, idx = _bag_rigs(bag)
    assert tests == {"first"} and len(desc_rigs) == 1 and status_rigs == desc_rigs, (tests, desc_rigs, status_rigs)
    final = int(idx.pop("final")[-1])
    np.testing.assert_array_equal(idx["/rig/actuator_state"], np.arange(final))  # one test, every sample, once
    # the sensors: one test's, each sample once, from 0 (a suspension slower than real time on a loaded machine may
    # not have computed the last seconds when the recorder gives up waiting for them)
    np.testing.assert_array_equal(idx["/suspension/sensors"], np.arange(idx["/suspension/sensors"].size))


def test_two_rigs_starting_together_run_the_test_once(ros_domain, tmp_path: Path) -> None:
    """Two rigs autostart the same test id at the same moment (as one StartTest answered by both): one runs it to
    the end; the other refuses (it heard the first running) or aborts at the first status of the one that started
    first (or at a tie has the smaller rig id); the recorder's bag holds the test of one rig only. Main: both ran it
    and the bag mixed them."""
    bag = tmp_path / "bag"
    logs = {n: tmp_path / f"{n}.log" for n in ("recorder", "rig_a", "rig_b")}
    # the rigs' topics only: no suspension runs, and a recorder of its streams would wait for them after the end
    procs = {"recorder": rosproc.start("recorder", {"output": str(bag), "stop_on_finish": True,
                                                    "topics": ["/rig/test", "/rig/status", "/rig/actuator_state"]},
                                       log=logs["recorder"])}
    try:
        for name in ("rig_a", "rig_b"):
            procs[name] = rosproc.start("rig", {**SINE, "duration": 2.0, "test_id": "both", "autostart": True,
                                                "autostart_wait": 30.0, "consumers": ["recorder"],
                                                "exit_on_finish": True}, log=logs[name])
        codes = {n: rosproc.wait_exit(procs[n], 90.0) for n in ("rig_a", "rig_b", "recorder")}
    finally:
        rosproc.stop_all(procs.values())
    rigs = sorted([codes["rig_a"], codes["rig_b"]])
    texts = _log(logs["rig_a"]) + _log(logs["rig_b"])
    assert rigs in ([0, 2], [0, 3]) and codes["recorder"] == 0, (codes, texts[-3000:])
    assert "another rig is active in this domain" in texts or "another rig, /rig#" in texts, texts[-3000:]
    tests, desc_rigs, status_rigs, idx = _bag_rigs(bag)
    assert tests == {"both"} and len(desc_rigs) == 1 and status_rigs == desc_rigs, (desc_rigs, status_rigs)
    final = int(idx.pop("final")[-1])
    np.testing.assert_array_equal(idx["/rig/actuator_state"], np.arange(final))  # one rig's stream, once


def test_an_empty_consumer_name_is_no_consumer(ros_domain, tmp_path: Path) -> None:
    """Item 11: consumers:=[''] waited autostart_wait for a consumer named ''."""
    log = tmp_path / "rig.log"
    rig = rosproc.start("rig", {**SINE, "duration": 0.5, "consumers": [""], "autostart": True,
                                "autostart_wait": 60.0, "exit_on_finish": True}, log=log)
    code = rosproc.wait_exit(rig, 120.0)
    rosproc.stop(rig)
    text = _log(log)
    assert code == 0 and "missing" not in text and "consumers []" in text, text[-2000:]
