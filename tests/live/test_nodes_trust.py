"""Trust in the live chain over DDS: no client can kill a node, no sample is
duplicated or silently lost, faults reach the rig status, and the rig says what it is doing."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _no_traceback(*logs: Path) -> None:
    for log in logs:
        if log.exists():
            text = log.read_text()
            assert "Traceback" not in text and "KeyboardInterrupt" not in text, f"{log.name}:\n{text[-3000:]}"


def _final(status: list, test_id: str):
    done = [s for s in status if s.test_id == test_id and s.state_name in ("finished", "fault")]
    return done[-1] if done else None


def _indices(bag: Path, topic: str) -> np.ndarray:
    from analysis.reader import open_bag

    with open_bag(bag) as b:
        firsts = [(int(r.msg["first_index"]), int(r.msg["count"])) for r in b.read_messages([topic])]
    return np.concatenate([np.arange(f, f + n) for f, n in firsts]) if firsts else np.zeros(0, dtype=int)


# ------------------------------------------------------------------------------------------ items 1, 2
def test_abort_then_a_second_test_keeps_the_rig_alive(ros_node, tmp_path) -> None:
    """Item 1: start a test, abort it, start another: when that one finishes the rig lives on (it died with
    ``ValueError: Logger severity cannot be changed between calls``)."""
    from rig_interfaces.msg import RigStatus, TestDescription
    from rig_interfaces.srv import StartTest, StopTest
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    log = tmp_path / "rig.log"
    rig = rosproc.start("rig", {"consumers": ["nobody"]}, log=log)
    try:
        r = rosproc.call(node, executor, StartTest, topics.SERVICE_START,
                         StartTest.Request(test=TestDescription(test_id="first", profile="sine", duration=30.0)))
        assert r.accepted, r.message
        assert rosproc.spin_until(executor, lambda: any(s.test_id == "first" and s.state_name == "running"
                                                        for s in status), 30.0)
        r = rosproc.call(node, executor, StopTest, topics.SERVICE_ABORT, StopTest.Request(reason="operator"))
        assert r.success, r.message
        r = rosproc.call(node, executor, StartTest, topics.SERVICE_START,
                         StartTest.Request(test=TestDescription(test_id="second", duration=0.5, start_delay=0.1)))
        assert r.accepted, r.message
        assert rosproc.spin_until(executor, lambda: _final(status, "second") is not None, 30.0)
        rosproc.spin_until(executor, lambda: rig.poll() is not None, 2.0)
        assert rig.poll() is None, f"the rig died after the second test:\n{log.read_text()[-3000:]}"
        r = rosproc.call(node, executor, StopTest, topics.SERVICE_STOP, StopTest.Request(reason="nothing runs"))
        assert not r.success and "no test is running" in r.message
    finally:
        code = rosproc.stop(rig)
    assert _final(status, "first").state_name == "fault" and _final(status, "first").reason == "aborted: operator"
    assert _final(status, "second").state_name == "finished"
    assert code == 0
    _no_traceback(log)


def test_bad_start_requests_are_refused_with_a_reason(ros_node, tmp_path) -> None:
    """Item 2: StartTest whose parameters_yaml is not YAML or carries a YAML tag (any client on the network can
    send it) is refused naming the field; the rig stays up and then accepts a valid test."""
    from rig_interfaces.msg import TestDescription
    from rig_interfaces.srv import StartTest
    from rig_sim import topics

    node, executor = ros_node
    log = tmp_path / "rig.log"
    rig = rosproc.start("rig", {"consumers": ["nobody"]}, log=log)
    try:
        for bad in ("[1,2", "!!python/object/apply:os.system ['echo pwned']", "servo_bandwidth: !custom 3",
                    "{servo_bandwidth: [1, 2]}"):
            r = rosproc.call(node, executor, StartTest, topics.SERVICE_START,
                             StartTest.Request(test=TestDescription(test_id="bad", parameters_yaml=bad)))
            assert not r.accepted and "parameters_yaml" in r.message, r.message
            rosproc.spin_until(executor, lambda: rig.poll() is not None, 0.3)
            assert rig.poll() is None, f"StartTest with parameters_yaml={bad!r} killed the rig"
        r = rosproc.call(node, executor, StartTest, topics.SERVICE_START,
                         StartTest.Request(test=TestDescription(test_id="good", duration=0.5, start_delay=0.1)))
        assert r.accepted, r.message
    finally:
        code = rosproc.stop(rig)
    assert code == 0
    assert "pwned" not in log.read_text().splitlines(), "the YAML tag was executed"
    _no_traceback(log)


# ------------------------------------------------------------------------------------------ item 3
def test_restarted_suspension_never_publishes_an_index_twice(ros_domain, tmp_path) -> None:
    """Item 3: SIGKILL the suspension mid-test and start a new one: the bag holds every sensor sample once."""
    bag = tmp_path / "bag"
    # the kill comes 1.5 s in (samples computed and published); the new suspension must come up while the test
    # still runs (it learns where its predecessor got to from the rig's running status) and catch up before the
    # recorder's end: the remaining 10.5 s hold a suspension start-up at load ~8 (8.5 s did not: 9500 of 10001)
    duration = 12.0
    susp = rosproc.start("suspension", {}, log=tmp_path / "suspension-1.log")
    rec = rosproc.start("recorder", {"output": str(bag), "stop_on_finish": True, "flush_interval": 0.5},
                        log=tmp_path / "recorder.log")
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.01, "duration": duration, "autostart": True,
                                "test_id": "restart", "consumers": ["suspension", "recorder"],
                                "autostart_wait": 60.0, "on_consumer_lost": "continue"}, log=tmp_path / "rig.log")
    susp2 = None
    try:
        log1 = tmp_path / "suspension-1.log"
        deadline = time.monotonic() + 90
        while "full_vehicle model" not in log1.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert rosproc.wait_test_elapsed("restart", 1.5), "the test never ran 1.5 s"  # computed and published
        susp.send_signal(signal.SIGKILL)
        susp.wait()
        susp2 = rosproc.start("suspension", {}, log=tmp_path / "suspension-2.log")
        assert rosproc.wait_exit(rec, 120.0) == 0, (tmp_path / "recorder.log").read_text()[-3000:]
    finally:
        rosproc.stop_all((rig, rec, susp, *([susp2] if susp2 else [])))
    n = int(round(duration / 1e-3)) + 1
    for topic in ("/suspension/sensors", "/suspension/state"):
        idx = _indices(bag, topic)
        values, counts = np.unique(idx, return_counts=True)
        assert counts.max() == 1, f"{topic}: {np.sum(counts > 1)} sample indices recorded twice"
        assert idx.size == n and np.array_equal(values, np.arange(n)), f"{topic}: {idx.size} of {n} samples"
    assert "recomputed, not published again" in (tmp_path / "suspension-2.log").read_text()
    _no_traceback(tmp_path / "rig.log", tmp_path / "recorder.log", tmp_path / "suspension-2.log")


def test_recorder_never_writes_a_sample_index_twice(ros_node, tmp_path) -> None:
    """Item 3: a duplicated block (a restarted publisher, a replay of the same test) is not written again."""
    from rig_interfaces.msg import ActuatorState, Progress, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    pub = node.create_publisher(ActuatorState, topics.ACTUATOR, qos.STREAM)
    pub_test = node.create_publisher(TestDescription, topics.TEST, qos.LATCHED)
    progress: list = []
    progress_sub = node.create_subscription(Progress, topics.PROGRESS, progress.append, qos.PROGRESS)
    bag = tmp_path / "bag"
    rec = rosproc.start("recorder", {"output": str(bag), "flush_interval": 0.2}, log=tmp_path / "recorder.log")
    try:
        assert rosproc.spin_until(executor, lambda: pub.get_subscription_count() >= 1
                                  and progress_sub.get_publisher_count() >= 1, 60.0)
        start_ns = 7_000_000_000
        desc = TestDescription(test_id="dup", sample_period=1e-3)
        desc.start_stamp.sec = 7
        pub_test.publish(desc)
        for first in (0, 20, 0, 20, 40):  # blocks 0 and 20 sent twice
            pub.publish(rosproc.actuator_state_msg(first, 20, start_ns, fill=0.001 * first))
            rosproc.spin_until(executor, lambda: False, 0.05)  # one block at a time, as the rig sends them
        # acknowledged is not written: the recorder reports each block it wrote (in order), the last one ends at 60
        assert rosproc.spin_until(executor, lambda: any(m.consumer == "recorder" and m.next_index >= 60
                                                        for m in progress), 30.0), [m.next_index for m in progress]
    finally:
        assert rosproc.stop(rec) == 0
    idx = _indices(bag, "/rig/actuator_state")
    assert idx.tolist() == list(range(60)), f"recorded indices {idx.tolist()}"
    _no_traceback(tmp_path / "recorder.log")


# ------------------------------------------------------------------------------------------ item 4
def test_foreign_test_is_ignored_by_recorder_and_suspension(ros_node, tmp_path) -> None:
    """Item 4: a 'finished' status, a description and blocks of another test id (what a player in the same
    domain sends) neither end the live recording early nor switch the suspension."""
    from rig_interfaces.msg import ActuatorState, RigStatus, SensorFrame, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    frames: list = []
    node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
    pub = node.create_publisher(ActuatorState, topics.ACTUATOR, qos.STREAM)
    pub_test = node.create_publisher(TestDescription, topics.TEST, qos.LATCHED)
    pub_status = node.create_publisher(RigStatus, topics.STATUS, qos.LATCHED)
    bag = tmp_path / "bag"
    # the foreign test comes 1 s in; the live one runs 3 s more, in which an early end or a switch would show
    duration = 4.0
    susp = rosproc.start("suspension", {"exit_on_finish": True}, log=tmp_path / "suspension.log")
    rec = rosproc.start("recorder", {"output": str(bag), "stop_on_finish": True, "flush_interval": 0.5},
                        log=tmp_path / "recorder.log")
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.01, "duration": duration, "autostart": True,
                                "exit_on_finish": True, "test_id": "live", "consumers": ["suspension", "recorder"],
                                "autostart_wait": 60.0}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: sum(f.count for f in frames) >= 1000, 90.0)
        # the replayed test: its description, blocks from sample 0 and its final status
        old = TestDescription(test_id="replayed-old-test", sample_period=1e-3, duration=0.1)
        old.start_stamp.sec = 100
        pub_test.publish(old)
        for first in (0, 50):
            pub.publish(rosproc.actuator_state_msg(first, 50, 100_000_000_000))
        pub_status.publish(RigStatus(state=RigStatus.FINISHED, state_name="finished", test_id="replayed-old-test",
                                     samples=100, reason="replayed"))
        assert rosproc.wait_exit(rec, 90.0) == 0, (tmp_path / "recorder.log").read_text()[-3000:]
    finally:
        rosproc.stop_all((rig, rec, susp))
    n = int(round(duration / 1e-3)) + 1
    idx = _indices(bag, "/suspension/sensors")
    assert idx.tolist() == list(range(n)), f"live recording has {idx.size} of {n} sensor samples"
    from analysis.reader import open_bag

    with open_bag(bag) as b:
        assert b.test_description()["test_id"] == "live"
    stamps = {f.header.stamp.sec for f in frames}
    assert 100 not in stamps, "the suspension computed the foreign test"
    assert "ignored" in (tmp_path / "recorder.log").read_text()
    assert "another test" in (tmp_path / "suspension.log").read_text()
    assert f"test live ended (finished): {n} samples computed" in (tmp_path / "suspension.log").read_text()
    _no_traceback(tmp_path / "rig.log", tmp_path / "recorder.log", tmp_path / "suspension.log")


def test_player_does_not_republish_rig_status_by_default(ros_node, tmp_path) -> None:
    """Item 4: a replay must not look like the live rig's status (publish_status:=true brings it back)."""
    from rig_interfaces.msg import RigStatus, TestDescription
    from rig_sim import topics
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.nodes import qos
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec

    node, executor = ros_node
    bag = write_run_bag(run_test(TestSpec(test_id="old", duration=1.0), load_vehicle()), tmp_path / "old", 10**18)
    status: list = []
    tests: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    node.create_subscription(TestDescription, topics.TEST, tests.append, qos.LATCHED)
    for publish_status in (False, True):
        status.clear()
        tests.clear()
        player = rosproc.start("player", {"bag": str(bag), "rate": 0.0, "publish_status": publish_status},
                               log=tmp_path / f"player-{publish_status}.log")
        try:
            assert rosproc.spin_until(executor, lambda: bool(tests), 60.0), "the replay sent no /rig/test"
            rosproc.spin_until(executor, lambda p=player: p.poll() is not None, 30.0)
            # the player left once every reader acknowledged what it sent: a status it sent is here to be taken;
            # that none was sent can only be shown by a while of nothing
            rosproc.spin_until(executor, lambda: bool(status), 1.0)
        finally:
            rosproc.stop(player)
        assert bool(status) == publish_status, f"publish_status={publish_status}: {len(status)} statuses"


# ------------------------------------------------------------------------------------------ item 5
def test_recorder_io_error_is_a_rig_fault_with_the_reason(ros_node, tmp_path) -> None:
    """Item 5: the bag file hits its size limit (EFBIG, as ENOSPC on a full disk): the recorder ends without a
    traceback (exit 4), reports ERROR on /recorder/diagnostics and the rig's status becomes fault with it."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from rig_interfaces.msg import RigStatus
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    diags: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    diag_sub = node.create_subscription(DiagnosticStatus, "/recorder/diagnostics", diags.append, qos.PROGRESS)
    bag = tmp_path / "bag"
    limit = 300_000  # bytes per file: a few chunks of the test, then "File too large"

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    log = tmp_path / "recorder.log"
    with open(log, "w") as out:
        rec = subprocess.Popen([str(rosproc.LIB / "recorder"), *rosproc.ros_args(
            {"output": str(bag), "stop_on_finish": True, "flush_interval": 0.2, "chunk_size": 65536})],
            stdout=out, stderr=subprocess.STDOUT, env=os.environ.copy(), preexec_fn=small_files)
    # this monitor must be matched before the error: a volatile diagnostic reaches the readers matched when it is
    # published (the recorder then waits for their acks); one matched late cannot have it
    assert rosproc.spin_until(executor, lambda: diag_sub.get_publisher_count() >= 1, 60.0), \
        "the recorder's diagnostics never matched"
    susp = rosproc.start("suspension", {}, log=tmp_path / "suspension.log")
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.01, "duration": 60.0, "autostart": True,
                                "test_id": "diskfull", "consumers": ["suspension", "recorder"],
                                "autostart_wait": 60.0}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: _final(status, "diskfull") is not None, 120.0), \
            log.read_text()[-3000:]
        code = rosproc.wait_exit(rec, 20.0)
    finally:
        rosproc.stop_all((rig, susp, rec))
    final = _final(status, "diskfull")
    assert final.state_name == "fault" and "recorder" in final.reason and "File too large" in final.reason, \
        final.reason
    assert final.elapsed < 55.0, "the rig carried on to the end"
    assert code == 4, log.read_text()[-3000:]
    # the ERROR may sit in this reader's queue, acknowledged but not yet taken: the executor stopped at the final
    # status, so spin again until it is taken (it was published before the recorder exited)
    assert rosproc.spin_until(executor, lambda: any(d.level == DiagnosticStatus.ERROR and d.hardware_id == "diskfull"
                                                    for d in diags), 10.0), [d.message for d in diags]
    _no_traceback(log, tmp_path / "rig.log")
    text = log.read_text()
    assert "I/O error, recording ended" in text
    # what was written before the error is readable: a gap-free prefix of the test from sample 0
    import warnings

    from analysis.reader import open_bag

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "truncated MCAP file": there was no room for the summary
        with open_bag(bag) as b:
            sensors = b.read("/suspension/sensors")
            in_file = {name: t.count for name, t in b.topics.items()}
            info = b.info
    assert len(sensors) > 500 and sensors.index[0] == 0 and np.all(np.diff(sensors.index) == 1)
    # metadata.yaml counts the messages that are in the file (it said 0: the one written at open stayed)
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert {k: v for k, v in listed.items() if v} == {k: v for k, v in in_file.items() if v}, (listed, in_file)
    assert info["message_count"] == sum(in_file.values()) > 0
    assert info["files"][0]["message_count"] == info["message_count"] and info["duration"]["nanoseconds"] > 0
    assert f"{info['message_count']} messages" in text


# ------------------------------------------------------------------------------------------ item 6
def test_lost_consumer_aborts_the_test_and_says_so(ros_node, tmp_path) -> None:
    """Item 6: the suspension killed mid-test -> status fault naming it (on_consumer_lost=abort, the default)."""
    from rig_interfaces.msg import RigStatus
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    susp = rosproc.start("suspension", {}, log=tmp_path / "suspension.log")
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.01, "duration": 60.0, "autostart": True,
                                "exit_on_finish": True, "test_id": "lost", "consumers": ["suspension"],
                                "autostart_wait": 60.0, "consumer_timeout": 2.0}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: any(s.test_id == "lost" and s.state_name == "running"
                                                        and s.elapsed > 1.0 for s in status), 90.0)
        susp.send_signal(signal.SIGKILL)
        killed_at = next(s.elapsed for s in reversed(status) if s.test_id == "lost")
        assert rosproc.spin_until(executor, lambda: _final(status, "lost") is not None, 60.0)
        code = rosproc.wait_exit(rig, 20.0)
    finally:
        rosproc.stop_all((rig, susp))
    final = _final(status, "lost")
    assert final.state_name == "fault" and "consumer lost" in final.reason and "suspension" in final.reason, \
        final.reason
    assert final.elapsed < killed_at + 10.0
    assert code == 3
    assert "consumer lost" in (tmp_path / "rig.log").read_text()


# ------------------------------------------------------------------------------------------ item 7
@pytest.mark.parametrize("delay", [0.3, 2.5, "running"], ids=["importing", "starting", "running"])
def test_session_sigint_in_every_state_is_clean(ros_domain, tmp_path, delay) -> None:
    """Item 7: SIGINT to session during start-up and while running: no traceback anywhere, exit 0, and a bag
    that exists is closed with the right counts."""
    from analysis.reader import open_bag

    bag = tmp_path / "bag"
    proc = subprocess.Popen([str(rosproc.LIB / "session"), "--test", str(ROOT / "config/tests/step.yaml"),
                             "--output", str(bag), "--set", "duration=30", "--no-summary"],  # summary: not here
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy())
    logs = tmp_path / "bag_logs"
    if delay == "running":
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (
                (logs / "recorder.log").exists() and "recording /suspension/sensors" in (logs / "recorder.log")
                .read_text()):
            time.sleep(0.1)
        time.sleep(1.0)  # the state under test is a time: 1 s into the recording, the test mid-way
    else:
        time.sleep(delay)  # the state under test is a time: 0.3 s (importing) or 2.5 s (nodes starting)
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"session did not end after SIGINT:\n{out}")
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    _no_traceback(*logs.glob("*.log"))
    if (bag / "metadata.yaml").exists():
        import yaml

        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        with open_bag(bag) as b:
            n = sum(1 for _ in b.read_messages())
        assert meta["message_count"] == n, f"metadata says {meta['message_count']}, the bag holds {n}"
        if delay == "running":
            assert n > 0


# ------------------------------------------------------------------------------------------ item 11
def test_status_at_2hz_with_progress_margins_and_log_lines(ros_node, tmp_path) -> None:
    """Item 11: /rig/status at 2 Hz while running (elapsed, duration, %, margins, consumers); log lines for
    waiting, start, each 10 % and the end; ``python -m rig_sim.ctl`` status / start / echo / abort."""
    from rig_interfaces.msg import ActuatorState, RigStatus, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    log = tmp_path / "rig.log"
    rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.02, "frequency": 1.0, "duration": 4.0,
                                "start_delay": 0.0, "autostart": True, "test_id": "talk",
                                "consumers": ["listener"], "autostart_wait": 60.0}, log=log)
    ctl = [sys.executable, "-m", "rig_sim.ctl", "--timeout", "30"]
    try:
        rosproc.spin_until(executor, lambda: "waiting for consumers" in log.read_text(), 60.0)
        # now become the consumer the rig waits for
        node.create_subscription(ActuatorState, topics.ACTUATOR, lambda _m: None, qos.STREAM)
        node.create_subscription(TestDescription, topics.TEST, lambda _m: None, qos.LATCHED)
        assert rosproc.spin_until(executor, lambda: _final(status, "talk") is not None, 60.0)
        rosproc.spin_until(executor, lambda: False, 0.5)  # statuses still on their way after the final one
        running = [s for s in status if s.test_id == "talk" and s.state_name == "running"]
        assert len(running) >= 0.7 * 2 * 4.0, f"{len(running)} running statuses in a 4 s test (2 Hz wanted)"
        idle = subprocess.run([*ctl, "status"], capture_output=True, text=True, timeout=120, env=os.environ.copy())
        assert idle.returncode == 0 and "rig: finished  test talk" in idle.stdout, idle.stdout + idle.stderr
        started = subprocess.run([*ctl, "start", str(ROOT / "config/tests/sine.yaml"), "--set", "test_id=by-ctl",
                                  "--set", "duration=60"], capture_output=True, text=True, timeout=120,
                                 env=os.environ.copy())
        assert started.returncode == 0 and "by-ctl started" in started.stdout, started.stdout + started.stderr
        echo = subprocess.run([*ctl, "echo", "/rig/status", "--count", "1"], capture_output=True, text=True,
                              timeout=120, env=os.environ.copy())
        assert echo.returncode == 0 and "by-ctl" in echo.stdout, echo.stdout + echo.stderr
        aborted = subprocess.run([*ctl, "abort", "--reason", "ctl test"], capture_output=True, text=True,
                                 timeout=120, env=os.environ.copy())
        assert aborted.returncode == 0 and "aborted" in aborted.stdout, aborted.stdout + aborted.stderr
        assert rosproc.spin_until(executor, lambda: _final(status, "by-ctl") is not None, 30.0)
    finally:
        rosproc.stop(rig)
    assert all(s.duration == 4.0 for s in running)
    pct = [s.percent for s in running]
    assert pct == sorted(pct) and 0 <= pct[0] < 30 and pct[-1] > 70
    final = _final(status, "talk")
    assert final.state_name == "finished" and final.percent == pytest.approx(100.0)
    # margins: limit minus the peak so far -- a 20 mm, 1 Hz sine: peak stroke ~20 mm, velocity ~0.126 m/s
    assert final.stroke_margin == pytest.approx(0.1 - 0.02, abs=2e-3)
    assert final.velocity_margin == pytest.approx(2.0 - 2 * np.pi * 0.02, abs=0.02)
    assert 0 < final.acceleration_margin < 200.0
    assert list(final.consumers) == ["listener"]
    assert _final(status, "by-ctl").reason == "aborted: ctl test"
    text = log.read_text()
    assert "waiting for consumers: missing listener" in text
    assert "test talk started" in text and "test talk ended" in text
    for p in range(10, 100, 10):
        assert f"test talk: {p} %" in text, f"no {p} % log line"


def _wait_until_running(name: str, log) -> None:
    """Until the node is seen doing its job from outside: the suspension's sensor stream offered in the graph, the
    player's first block received by a listener of its stream (at most 90 s)."""
    from rig_interfaces.msg import ActuatorState
    from rig_sim import topics
    from rig_sim.nodes import qos

    with rosproc.listener("state_probe") as (node, executor):
        if name == "suspension":
            seen = rosproc.spin_until(executor, lambda: node.count_publishers(topics.SENSORS) >= 1, 90.0)
        else:
            got: list = []
            node.create_subscription(ActuatorState, topics.ACTUATOR, got.append, qos.STREAM)
            seen = rosproc.spin_until(executor, lambda: bool(got), 90.0)
    assert seen, f"{name} never came up:\n{log.read_text()[-2000:]}"


@pytest.mark.parametrize("case", ["rig-waiting-SIGTERM", "rig-running-SIGINT", "suspension-idle-SIGINT",
                                  "player-playing-SIGTERM"])
def test_each_node_ends_cleanly_on_a_signal(ros_domain, tmp_path, case: str) -> None:
    """Item 7, process by process: SIGINT / SIGTERM in each state -> exit 0, no traceback in the log."""
    name, state, signame = case.split("-")
    log = tmp_path / f"{name}.log"
    if name == "rig":
        params = {"autostart": True, "consumers": ["nobody"], "duration": 60.0,
                  "autostart_wait": 60.0 if state == "waiting" else 0.0}
        ready = "waiting for consumers" if state == "waiting" else "started"
    elif name == "suspension":
        params, ready = {}, None
    else:
        from rig_sim.engine.run import run_test
        from rig_sim.model.params import load_vehicle
        from rig_sim.recording import write_run_bag
        from rig_sim.rig.description import TestSpec

        # 8 s of bag at rate 1: still playing when the signal comes (it comes at the first block received); one
        # corner, since what is played does not matter here, only that the player is playing
        bag = write_run_bag(run_test(TestSpec(test_id="play", duration=8.0, model="corner"), load_vehicle()),
                            tmp_path / "b", 10**18)
        # wait_for_subscribers 0: the probe listens to the stream, not to /rig/test (the first played topic) that
        # the player would wait for
        params, ready = {"bag": str(bag), "wait_for_subscribers": 0}, None
    proc = rosproc.start(name, params, log=log)
    try:
        if ready:
            deadline = time.monotonic() + 90
            while ready not in log.read_text() and time.monotonic() < deadline:
                time.sleep(0.1)
            assert ready in log.read_text(), log.read_text()[-2000:]
        else:
            _wait_until_running(name, log)
        assert proc.poll() is None, log.read_text()[-2000:]
        proc.send_signal(getattr(signal, signame))
        code = rosproc.wait_exit(proc, 20.0)
    finally:
        rosproc.stop(proc, signal.SIGKILL)
    assert code == 0, log.read_text()[-3000:]
    _no_traceback(log)
