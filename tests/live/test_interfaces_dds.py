"""Every rig_interfaces message and service crosses Fast DDS between two processes intact."""

from __future__ import annotations

import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds

rclpy = pytest.importorskip("rclpy")
import rosproc  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_fill import as_plain, fill  # noqa: E402

PEER = Path(__file__).resolve().parents[1] / "peers" / "interface_peer.py"
SEED = 20261212


def test_every_message_type_and_service_crosses_processes(ros_domain: int) -> None:
    from peers.interface_peer import MESSAGE_TYPES

    import rig_interfaces.msg as rim
    import rig_interfaces.srv as ris

    peer = subprocess.Popen([sys.executable, str(PEER), str(SEED)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    with rosproc.listener("interface_checker") as (node, executor):
        try:
            assert peer.stdout.readline().strip() == "ready"
            # the peer builds its messages from the same seeded generator, in the same order
            rng = random.Random(SEED)
            expected = {name: fill(getattr(rim, name)(), rng) for name in MESSAGE_TYPES}
            received: dict[str, object] = {}
            qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
            for name in MESSAGE_TYPES:
                node.create_subscription(getattr(rim, name), f"/peer/{name}",
                                         lambda msg, name=name: received.setdefault(name, msg), qos)
            deadline = time.monotonic() + 30.0
            while len(received) < len(MESSAGE_TYPES) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            assert sorted(received) == sorted(MESSAGE_TYPES), f"missing: {set(MESSAGE_TYPES) - set(received)}"
            for name in MESSAGE_TYPES:
                got, want = as_plain(received[name]), as_plain(expected[name])
                for field in want:
                    assert got[field] == want[field], f"{name}.{field}: {got[field]!r} != {want[field]!r}"
                assert received[name] == expected[name]

            request = ris.StartTest.Request()
            request.test.test_id = "step-001"
            request.test.profile = "step"
            request.test.amplitude = 0.0125
            request.test.duration = 2.0
            response = rosproc.call(node, executor, ris.StartTest, "/peer/start_test", request, 20.0)
            assert (response.accepted, response.message, response.test_id) == (True, "profile=step amplitude=0.0125",
                                                                                 "100-pets")
            stopped = rosproc.call(node, executor, ris.StopTest, "/peer/stop", ris.StopTest.Request(reason="operator"),
                                   20.0)
            assert stopped.message == "stopped: operator"
        finally:
            peer.stdin.close()
            try:
                peer.wait(timeout=10)
            except subprocess.TimeoutExpired:
                peer.kill()
