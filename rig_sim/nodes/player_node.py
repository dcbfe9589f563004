"""The player node (``ros2 run rig_sim player``): replays a rosbag2 MCAP bag.

Publishes the bag's messages as recorded (the serialized CDR bytes, never re-encoded) with their
original timing (receive times of the recording), scaled by ``rate``, from ``start_offset`` seconds
into the bag, optionally in a ``loop``, with topic remapping (``remap: ['/a:=/b']``) and ``/clock``
(the recording's time at each message, like ``ros2 bag play --clock``). rig_sim's own topics are
republished with their QoS of :mod:`rig_sim.topics` (its streams: transient local, depth 1000, so a reader that
matches after the first blocks still gets them); other topics offered TRANSIENT_LOCAL in the recording are
republished latched (depth 1), the rest with the streams' QoS.

Like ``ros2 bag play``: a topic whose message type is not installed here is skipped with one warning and
the rest plays. A bag that cannot be read, is truncated (an unfinished recording: ``mcap recover`` or
re-record it), or yields no message to play ends the player with a one-line error and exit code 2, as does a
bad parameter (``rate`` outside (0, 1000], a ``remap`` that is not ``'/from:=/to'``, ...).

``/rig/status`` is not republished unless ``publish_status`` is true: a replay in the domain of a live rig
must not look like that rig's status (the recorder and suspension follow their test id anyway).
"""

from __future__ import annotations

import sys
import time

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rig_sim import topics
from rig_sim.bag.reader import BagError, open_bag
from rig_sim.nodes import nodeutil, qos, teardown
from rig_sim.nodes.nodeutil import Param
from rig_sim.nodes.typeutil import message_class
from rig_sim.topics import RECORDED

PARAMETERS: list[Param] = [
    Param("bag", "", "bag directory or .mcap file to play (required)", None),
    Param("rate", 1.0, "playback rate factor [-]; 0 = no waits", (0.0, 1000.0)),  # rclpy refuses -1, 1e6
    Param("start_offset", 0.0, "skip this much of the bag [s]", (0.0, 1e9)),
    Param("loop", False, "play again from the start at the end", None),
    Param("topics", [""], "topics to play; [''] = all", None),
    Param("remap", [""], "topic remappings 'from:=to'", None),
    Param("clock", True, "publish /clock from the bag time", None),
    Param("wait_for_subscribers", 1, "wait until the first played topic (the first of 'topics' that is played, or "
          "of the bag's topics) has this many subscribers before playing; the other topics are not waited for [-]",
          (0, 1000)),
    Param("wait_timeout", 10.0, "wait_for_subscribers waits at most this long, then plays anyway [s]; 0 = no limit",
          (0.0, 86400.0)),
    Param("publish_status", False, "republish /rig/status from the bag (off: only the live rig publishes it)", None),
]
SUMMARY = __doc__.split("\n\n")[0]


def _ok() -> bool:
    """ROS is up and no SIGINT / SIGTERM has arrived."""
    return rclpy.ok() and not nodeutil.stop_requested()


def _latched(qos_text: str) -> bool:
    try:
        profiles = yaml.safe_load(qos_text) or []
    except yaml.YAMLError:
        return False
    return any(isinstance(p, dict) and p.get("durability") == "transient_local" for p in profiles)


def _remaps(entries: list[str]) -> dict[str, str]:
    """``['/a:=/b', ...]`` -> {'/a': '/b'}; ValueError naming an entry that is not two topic names."""
    out = {}
    for r in entries:
        if not r:
            continue
        src, sep, dst = r.partition(":=")
        if not sep or not src.startswith("/") or not dst.startswith("/") or len(dst) < 2:
            raise ValueError(f"parameter remap: {r!r} is invalid: allowed 'FROM:=TO', two topic names (/a:=/b)")
        out[src] = dst
    return out


class PlayerNode(Node):
    """Replays one bag."""

    def __init__(self) -> None:
        super().__init__("player")
        nodeutil.declare(self, PARAMETERS)
        path = self.get_parameter("bag").value
        if not path:
            raise ValueError("parameter 'bag' is required (-p bag:=<bag directory>)")
        self.bag = open_bag(path, strict=True)  # a truncated bag is an error (BagError), not a silent short play
        wanted = [t for t in self.get_parameter("topics").value if t] or list(self.bag.topics)
        missing = [t for t in wanted if t not in self.bag.topics]
        if missing:
            raise ValueError(f"parameter topics: {missing} are not in {path} (it has {sorted(self.bag.topics)})")
        if topics.STATUS in wanted and not self.get_parameter("publish_status").value:
            wanted.remove(topics.STATUS)
            self.get_logger().info(f"{topics.STATUS} not republished (publish_status:=true to replay it)")
        remap = _remaps(self.get_parameter("remap").value)
        self.pubs = {}
        for t in wanted:
            info = self.bag.topics[t]
            try:
                cls = message_class(info.type)
            except ValueError as exc:  # as ros2 bag play: warn once, play the rest
                self.get_logger().warning(f"topic {t} skipped: {exc}")
                continue
            # rig_sim's own topics keep their QoS (rig_sim.topics): its streams are transient local too, but a
            # depth-1 (latched) writer drops every block a reader has not acknowledged yet when the next is sent
            known = RECORDED.get(t)
            profile = qos.profile(known[1]) if known else qos.LATCHED if _latched(info.qos) else qos.STREAM
            self.pubs[t] = self.create_publisher(cls, remap.get(t, t), profile)
        self.topics = list(self.pubs)
        if not any(self.bag.topics[t].count for t in self.topics):
            raise ValueError(f"{path} has no message to play on {self.topics or wanted} "
                             f"(topics in the bag: { {t: i.count for t, i in self.bag.topics.items()} })")
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK) if (
            self.get_parameter("clock").value and topics.CLOCK not in wanted) else None

    def play(self) -> int:
        """Play (loops if asked); returns the number of messages published."""
        rate = float(self.get_parameter("rate").value)
        offset_ns = int(float(self.get_parameter("start_offset").value) * 1e9)
        need = int(self.get_parameter("wait_for_subscribers").value)
        if need:  # the first played topic only (the Param text says so)
            first = self.pubs[self.topics[0]]
            limit = float(self.get_parameter("wait_timeout").value)
            if first.get_subscription_count() < need:
                self.get_logger().info(f"waiting for {need} subscriber(s) of {first.topic_name} (the first played "
                                       f"topic, wait_for_subscribers) before playing, at most {limit:g} s")
            deadline = time.monotonic() + (limit or float("inf"))
            while _ok() and first.get_subscription_count() < need and time.monotonic() < deadline:
                rclpy.spin_once(self, timeout_sec=0.05)
            if first.get_subscription_count() < need:
                self.get_logger().warning(f"{first.get_subscription_count()} of {need} subscriber(s) of "
                                          f"{first.topic_name} after {limit:g} s (wait_timeout): playing anyway")
        count = 0
        while _ok():
            t_first = None
            wall0 = time.monotonic()
            for topic, log_time, _, data in self.bag.raw_messages(self.topics):
                if t_first is None:
                    t_first = log_time + offset_ns
                if log_time < t_first:
                    continue
                if rate > 0:
                    due = wall0 + (log_time - t_first) / 1e9 / rate
                    while (delay := due - time.monotonic()) > 0 and _ok():
                        rclpy.spin_once(self, timeout_sec=min(delay, 0.05))
                if not _ok():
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
    """Entry point of ``ros2 run rig_sim player``; exit codes in ``rig_sim.nodes.nodeutil``."""
    nodeutil.exit_if_help("player", SUMMARY, PARAMETERS, args)
    nodeutil.install_signal_handlers()
    if nodeutil.stop_requested():
        sys.exit(nodeutil.EXIT_OK)
    nodeutil.init_ros(args)
    # a bad parameter, a bag that cannot be read (also ELOOP, permissions), nothing to play: one line, exit 2
    node = nodeutil.create_node("player", PlayerNode, usage_errors=(BagError,))
    n = -1
    try:
        n = node.play()
        node.get_logger().info(f"played {n} messages")
        # a moment for readers still being discovered: the player waited for subscribers of its first topic only,
        # and a reader of another topic that matches after the last message still fetches the latched history
        deadline = time.monotonic() + 1.0
        while _ok() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if _ok():  # and wait (<= 5 s) until every reliable reader acknowledged all of it
            nodeutil.flush(node, list(node.pubs.values()), 5.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real error; otherwise Ctrl-C / SIGTERM invalidated the context mid-publish
    finally:
        node.bag.close()
        nothing = n == 0 and not nodeutil.stop_requested()
        teardown.leave(node, 1 if nothing else nodeutil.EXIT_OK)
    if nothing:
        raise SystemExit(f"player: played no message from {node.bag.path} (start_offset beyond the end?)")


if __name__ == "__main__":
    main()
