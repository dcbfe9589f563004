"""A separate process that publishes one seeded message of every rig_interfaces type and serves
both services, so tests can check what crosses Fast DDS between processes.

Usage: python interface_peer.py SEED   (runs until stdin closes or SIGTERM)
"""

from __future__ import annotations

import random
import sys
import threading
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ros_fill import fill

import rig_interfaces.msg as rim
import rig_interfaces.srv as ris

MESSAGE_TYPES = ["PostBlock", "ActuatorState", "SensorFrame", "CornerState", "SuspensionState", "RigStatus",
                 "TestDescription", "Progress"]
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class InterfacePeer(Node):
    def __init__(self, seed: int) -> None:
        super().__init__("interface_peer")
        rng = random.Random(seed)
        self._pubs = []
        for name in MESSAGE_TYPES:
            msg = fill(getattr(rim, name)(), rng)
            pub = self.create_publisher(getattr(rim, name), f"/peer/{name}", LATCHED)
            pub.publish(msg)
            self._pubs.append(pub)
        self.create_service(ris.StartTest, "/peer/start_test", self._on_start)
        self.create_service(ris.StopTest, "/peer/stop", self._on_stop)

    def _on_start(self, request: ris.StartTest.Request, response: ris.StartTest.Response) -> ris.StartTest.Response:
        response.accepted = request.test.duration > 0.0
        response.message = f"profile={request.test.profile} amplitude={request.test.amplitude!r}"
        response.test_id = request.test.test_id[::-1]
        return response

    def _on_stop(self, request: ris.StopTest.Request, response: ris.StopTest.Response) -> ris.StopTest.Response:
        response.success = True
        response.message = f"stopped: {request.reason}"
        return response


def main() -> None:
    rclpy.init()
    node = InterfacePeer(int(sys.argv[1]))
    threading.Thread(target=lambda: (sys.stdin.read(), rclpy.try_shutdown()), daemon=True).start()
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
