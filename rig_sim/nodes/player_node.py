"""The player node (``ros2 run rig_sim player``): replays a rosbag2 MCAP bag.

Publishes the bag's messages as recorded (the serialized CDR bytes, never re-encoded) with their
original timing (receive times of the recording), scaled by ``rate``, from ``start_offset`` seconds
into the bag, optionally in a ``loop``, with topic remapping (``remap: ['/a:=/b']``) and ``/clock``
(the recording's time at each message, like ``ros2 bag play --clock``). Latched topics (offered
TRANSIENT_LOCAL in the recording) are republished latched.

Like ``ros2 bag play``: a topic whose message type is not installed here is skipped with one warning and
the rest plays. A bag that cannot be read, is truncated (an unfinished recording: ``mcap recover`` or
re-record it), or yields no message to play ends the player with a one-line error and exit code 1.
"""

from __future__ import annotations

import time

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rig_sim.bag.reader import BagError, open_bag
from rig_sim.nodes import qos
from rig_sim.nodes.typeutil import message_class


def _latched(qos_text: str) -> bool:
    try:
        profiles = yaml.safe_load(qos_text) or []
    except yaml.YAMLError:
        return False
    return any(isinstance(p, dict) and p.get("durability") == "transient_local" for p in profiles)


class PlayerNode(Node):
    """Replays one bag."""

    def __init__(self) -> None:
        super().__init__("player")
        self.declare_parameter("bag", "", ParameterDescriptor(description="bag directory or .mcap file to play"))
        self.declare_parameter("rate", 1.0, ParameterDescriptor(description="playback rate factor [-]; 0 = no waits"))
        self.declare_parameter("start_offset", 0.0, ParameterDescriptor(description="skip this much of the bag [s]"))
        self.declare_parameter("loop", False, ParameterDescriptor(description="play again from the start at the end"))
        self.declare_parameter("topics", [""], ParameterDescriptor(description="topics to play; [''] = all"))
        self.declare_parameter("remap", [""], ParameterDescriptor(description="topic remappings 'from:=to'"))
        self.declare_parameter("clock", True, ParameterDescriptor(description="publish /clock from the bag time"))
        self.declare_parameter("wait_for_subscribers", 0, ParameterDescriptor(
            description="wait until the first stream topic has this many subscribers before playing"))
        path = self.get_parameter("bag").value
        if not path:
            raise SystemExit("player: parameter 'bag' is required (-p bag:=<bag directory>)")
        self.bag = open_bag(path, strict=True)  # a truncated bag is an error (BagError), not a silent short play
        wanted = [t for t in self.get_parameter("topics").value if t] or list(self.bag.topics)
        missing = [t for t in wanted if t not in self.bag.topics]
        if missing:
            raise SystemExit(f"player: topics {missing} are not in {path} (it has {sorted(self.bag.topics)})")
        remap = dict(r.split(":=", 1) for r in self.get_parameter("remap").value if r)
        self.pubs = {}
        for t in wanted:
            info = self.bag.topics[t]
            try:
                cls = message_class(info.type)
            except ValueError as exc:  # as ros2 bag play: warn once, play the rest
                self.get_logger().warning(f"topic {t} skipped: {exc}")
                continue
            profile = qos.LATCHED if _latched(info.qos) else qos.STREAM
            self.pubs[t] = self.create_publisher(cls, remap.get(t, t), profile)
        self.topics = list(self.pubs)
        if not any(self.bag.topics[t].count for t in self.topics):
            raise SystemExit(f"player: {path} has no message to play on {self.topics or wanted} "
                             f"(topics in the bag: { {t: i.count for t, i in self.bag.topics.items()} })")
        self.clock_pub = self.create_publisher(Clock, qos.TOPIC_CLOCK, qos.CLOCK) if (
            self.get_parameter("clock").value and qos.TOPIC_CLOCK not in wanted) else None

    def play(self) -> int:
        """Play (loops if asked); returns the number of messages published."""
        rate = float(self.get_parameter("rate").value)
        offset_ns = int(float(self.get_parameter("start_offset").value) * 1e9)
        need = int(self.get_parameter("wait_for_subscribers").value)
        if need:
            first = self.pubs[self.topics[0]]
            while rclpy.ok() and first.get_subscription_count() < need:
                rclpy.spin_once(self, timeout_sec=0.05)
        count = 0
        while rclpy.ok():
            t_first = None
            wall0 = time.monotonic()
            for topic, log_time, _, data in self.bag.raw_messages(self.topics):
                if t_first is None:
                    t_first = log_time + offset_ns
                if log_time < t_first:
                    continue
                if rate > 0:
                    due = wall0 + (log_time - t_first) / 1e9 / rate
                    while (delay := due - time.monotonic()) > 0:
                        rclpy.spin_once(self, timeout_sec=min(delay, 0.05))
                if not rclpy.ok():
                    return count
                self.pubs[topic].publish(bytes(data))
                if self.clock_pub is not None:
                    clock = Clock()
                    clock.clock.sec, clock.clock.nanosec = divmod(log_time, 1_000_000_000)
                    self.clock_pub.publish(clock)
                count += 1
            if not self.get_parameter("loop").value:
                break
        return count


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim player``."""
    rclpy.init(args=args)
    try:
        node = PlayerNode()
    except BagError as exc:
        rclpy.try_shutdown()
        raise SystemExit(f"player: {exc}") from None
    except SystemExit:
        rclpy.try_shutdown()
        raise
    n = -1
    try:
        n = node.play()
        node.get_logger().info(f"played {n} messages")
        deadline = time.monotonic() + 1.0  # let reliable subscribers fetch the tail
        while rclpy.ok() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real error; otherwise Ctrl-C / SIGTERM invalidated the context mid-publish
    finally:
        node.bag.close()
        node.destroy_node()
        rclpy.try_shutdown()
    if n == 0:
        raise SystemExit(f"player: played no message from {node.bag.path} (start_offset beyond the end?)")


if __name__ == "__main__":
    main()
