"""Discovery and delivery on the way in and out (a suspension stream lost at discovery, messages lost in CI).

Each test fails without the fix it guards:
- participants that join an idle one on the domain must meet it quickly: Fast DDS answers a new participant once,
  the idle participant's answer is often lost, and without ``config/dds/fastdds.xml`` the pair met only at the next
  announcement, up to 3 s later;
- the rig starts a test only once its consumers, by name, subscribe: any other subscriber (a foxglove node) used to
  count as one of them;
- a suspension with named ``consumers`` leaves only after they have every sample;
- a late joiner (a restarted suspension) gets the latched test description together with the stream's history:
  the history burst overflowed the writer's 512 KiB shared-memory segment, the one description sample was dropped
  and Fast DDS repaired it only at the writer's next periodic heartbeat, 3 s by default (fails with a 512 KiB
  segment and the default heartbeat).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

PROBE = r'''
import json, sys, time, rclpy
from std_msgs.msg import Int64
from rig_sim.nodes import nodeutil, qos
i, n, seconds = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
nodeutil.use_dds_profile()
rclpy.init()
node = rclpy.create_node(f"probe{i}")
pub = node.create_publisher(Int64, f"/probe_{i}", qos.STREAM)
node.create_timer(0.02, lambda: pub.publish(Int64(data=i)))
print(json.dumps({"ready": time.time()}), flush=True)
end = time.monotonic() + seconds
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
'''


@pytest.mark.slow
def test_participants_joining_an_idle_one_meet_it_within_a_second(ros_node) -> None:
    """The test's listener is the idle, older participant; three probes start at once, three times. Measured
    before the profile: in 10 of 20 such rounds a probe was heard only 2.3-2.8 s after it started."""
    from std_msgs.msg import Int64

    from rig_sim.nodes import qos

    node, executor = ros_node
    worst = 0.0
    for round_ in range(3):
        first: dict[int, float] = {}

        def heard(msg: Int64, first: dict[int, float] = first) -> None:
            first.setdefault(msg.data, time.time())

        subs = [node.create_subscription(Int64, f"/probe_{i}", heard, qos.STREAM) for i in range(3)]
        # idle: the listener's own initial announcements are over (they come once, when it is created; new
        # subscriptions are no participant announcement)
        rosproc.spin_until(executor, lambda: False, 1.5 if round_ == 0 else 0.2)
        procs = [subprocess.Popen([sys.executable, "-c", PROBE, str(i), "3", "4"], stdout=subprocess.PIPE, text=True)
                 for i in range(3)]
        try:
            rosproc.spin_until(executor, lambda first=first: len(first) == 3, 6.0)
            ready = [json.loads(p.stdout.readline())["ready"] for p in procs]
        finally:
            for p in procs:  # heard (or not) by now: the probes' remaining seconds would only be waited out
                p.terminate()
                p.communicate(timeout=30)
        for s in subs:
            node.destroy_subscription(s)
        assert len(first) == 3, f"round {round_}: heard only probes {sorted(first)}"
        worst = max(worst, *(first[i] - ready[i] for i in range(3)))
    assert worst < 1.0, f"a probe was heard {worst:.2f} s after it started (the 3 s announcement gap)"


def test_rig_waits_for_its_consumers_by_name_not_for_any_subscriber(ros_node, tmp_path: Path) -> None:
    """An extra subscriber of the actuator stream and the test topic (here the test's listener, in the issue the
    foxglove node) must not let the rig start before the named consumer subscribed."""
    from rig_interfaces.msg import ActuatorState, RigStatus, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(ActuatorState, topics.ACTUATOR, lambda _m: None, qos.STREAM)
    node.create_subscription(TestDescription, topics.TEST, lambda _m: None, qos.LATCHED)
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    log = tmp_path / "rig.log"
    rig = rosproc.start("rig", {"profile": "step", "duration": 0.5, "start_delay": 0.0, "autostart": True,
                                "consumers": ["suspension"], "autostart_wait": 60.0}, log=log)
    susp = None
    try:
        assert rosproc.spin_until(executor, lambda: "waiting for consumers: missing suspension" in log.read_text(),
                                  60.0), log.read_text()
        rosproc.spin_until(executor, lambda: "started" in log.read_text(), 3.0)
        assert "started" not in log.read_text(), f"the rig started without the suspension:\n{log.read_text()}"
        susp = rosproc.start("suspension", {}, log=tmp_path / "suspension.log")
        assert rosproc.spin_until(executor, lambda: any(s.state_name == "finished" for s in status), 60.0), \
            log.read_text()
    finally:
        rosproc.stop_all((rig, *([susp] if susp is not None else [])))


def test_suspension_leaves_only_after_its_named_consumer_has_every_sample(ros_domain, tmp_path: Path) -> None:
    """The consumer ('probe') joins only after the test ended; the suspension (exit_on_finish) used to leave 1 s
    after the end, taking the samples in its history with it. Now it waits for 'probe' and its acknowledgements."""
    from rig_interfaces.msg import SensorFrame, SuspensionState
    from rig_sim import topics
    from rig_sim.nodes import qos

    susp_log = tmp_path / "suspension.log"
    susp = rosproc.start("suspension", {"exit_on_finish": True, "consumers": ["probe"], "flush_timeout": 60.0},
                         log=susp_log)
    rig = rosproc.start("rig", {"profile": "step", "duration": 0.5, "start_delay": 0.0, "autostart": True,
                                "exit_on_finish": True, "consumers": ["suspension"], "autostart_wait": 60.0},
                        log=tmp_path / "rig.log")
    frames: list = []
    states: list = []
    code = None
    try:
        assert rosproc.wait_exit(rig, 60.0) == 0, (tmp_path / "rig.log").read_text()
        deadline = time.monotonic() + 30.0
        while "ended (finished)" not in susp_log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert "ended (finished)" in susp_log.read_text(), susp_log.read_text()
        time.sleep(2.0)  # before the fix the suspension had left 1 s after the end
        assert susp.poll() is None, f"the suspension left before its consumer came:\n{susp_log.read_text()}"
        with rosproc.listener("probe") as (node, executor):
            node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
            node.create_subscription(SuspensionState, topics.STATE, states.append, qos.STREAM)
            rosproc.spin_until(executor, lambda: sum(f.count for f in frames) >= 501
                               and sum(s.count for s in states) >= 501, 30.0)
            deadline = time.monotonic() + 30.0
            while code is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)  # acknowledge what arrives while the suspension finishes
                code = susp.poll()
    finally:
        rosproc.stop_all((rig, susp))
    assert sum(f.count for f in frames) == 501 and sum(s.count for s in states) == 501
    assert code == 0, susp_log.read_text()
    assert "leaving before" not in susp_log.read_text(), susp_log.read_text()


JOINER = r'''
import json, sys, time, rclpy, rclpy.executors
from rig_interfaces.msg import ActuatorState, TestDescription
from rig_sim import topics
from rig_sim.nodes import nodeutil, qos
nodeutil.use_dds_profile()
rounds, pair, limit_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
for _ in range(rounds):  # each round: `pair` new participants join at once, each its own context
    joiners = []
    for k in range(pair):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node(f"joiner{k}", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        t0, first = time.time(), {}
        node.create_subscription(ActuatorState, topics.ACTUATOR,
                                 lambda m, first=first, t0=t0: first.setdefault("block", time.time() - t0), qos.STREAM)
        node.create_subscription(TestDescription, topics.TEST,
                                 lambda m, first=first, t0=t0: first.setdefault("test", time.time() - t0), qos.LATCHED)
        joiners.append((context, node, executor, first))
    end = time.monotonic() + limit_s
    while time.monotonic() < end and any(len(j[3]) < 2 for j in joiners):
        for _, _, executor, _ in joiners:
            executor.spin_once(timeout_sec=0.005)
    for context, node, executor, first in joiners:
        print(json.dumps(first), flush=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
'''


@pytest.mark.slow
def test_late_joiners_get_the_latched_description_with_the_stream_history(ros_node) -> None:
    """The test's node plays the rig: 300 blocks (~3 MB) of ~10 kB actuator blocks already sent, more at 20 Hz
    (reliable, transient local), and one latched test description. Joiners (a restarted suspension, a recorder)
    arrive two at a time; each must get the description within 1 s of its first block. With a 512 KiB shared-memory
    segment and the default 3 s heartbeat a joiner's description came seconds after its first block (the history
    burst overflowed the sender's segment; the description was repaired only at its writer's next heartbeat);
    config/dds/fastdds.xml prevents it (counts in docs/performance.md)."""
    from rig_interfaces.msg import ActuatorState, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    blocks = node.create_publisher(ActuatorState, topics.ACTUATOR, qos.STREAM)
    latched = node.create_publisher(TestDescription, topics.TEST, qos.LATCHED)
    latched.publish(TestDescription(test_id="late_join", sample_period=1e-3))
    sent = [0]

    def tick() -> None:
        blocks.publish(rosproc.actuator_state_msg(sent[0] * 50, 50, 10**9))
        sent[0] += 1

    for _ in range(300):  # 15 s of the test already sent: ~3 MB of history for every joiner
        tick()
    node.create_timer(0.05, tick)
    rosproc.spin_until(executor, lambda: False, 1.0)  # the stream running at 20 Hz before the first joiner
    limit_s = 6.0
    rounds = 8
    # one process for every joiner (each a participant of its own, two joining at once per round): a process per
    # joiner would add nothing to what DDS sees but a Python start-up
    proc = subprocess.Popen([sys.executable, "-c", JOINER, str(rounds), "2", str(limit_s)], stdout=subprocess.PIPE,
                            text=True)
    try:
        rosproc.spin_until(executor, lambda: proc.poll() is not None, rounds * limit_s + 60)
        lines = proc.communicate(timeout=30)[0].strip().splitlines()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and len(lines) == 2 * rounds, (proc.returncode, lines)
    late: list[str] = []
    for k, line in enumerate(lines):
        first = json.loads(line)
        assert "block" in first, f"round {k // 2}: a joiner got no actuator block in {limit_s} s"
        delay = first.get("test", limit_s) - first["block"]
        if delay > 1.0:
            late.append(f"round {k // 2}: description {delay:.2f} s after the first block")
    assert not late, "; ".join(late)
