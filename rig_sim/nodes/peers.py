"""One rig per domain: what a rig knows of the other rigs in its ROS domain, from their statuses.

Two rigs in one domain would both run every StartTest, and every consumer would get two mixed streams. So each rig
names itself (``nodeutil.new_rig_id``: in its status's ``header.frame_id`` and its test description), listens to
``/rig/status``, refuses to start while another rig runs a test, and when two tests started at the same moment
(one StartTest answered by both), the one that started later -- at a tie the larger rig id -- aborts. A status
stamped long ago is a replay's (a player with ``publish_status:=true``), not a live rig's: it is noted, never obeyed.
No rclpy here: the statuses are anything with RigStatus's fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rig_sim.nodes.nodeutil import rig_of_status

#: states in which a rig is running a test
ACTIVE = ("settling", "running")
#: a status stamped longer ago than this [s] was not sent by a live rig now (a replay)
LIVE_S = 5.0
#: a running rig publishes its status at 2 Hz: none for this long [s] and it is taken as stopped (died)
FRESH_S = 2.0
#: two tests whose elapsed times differ by less than this [s] started together: the larger rig id yields
TIE_S = 0.25


@dataclass
class Peer:
    """The last status of another rig: its state and test, when it came (monotonic [s]) and whether it is live."""

    rig_id: str
    state_name: str
    test_id: str
    elapsed: float  # [s]
    percent: float  # [%]
    received: float  # monotonic time [s]
    live: bool


def _stamp_ns(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


class RigPeers:
    """The other rigs a rig has heard of (``rig_id`` is its own identity)."""

    def __init__(self, rig_id: str) -> None:
        self.rig_id = rig_id
        self.peers: dict[str, Peer] = {}

    def heard(self, msg: Any, now_ns: int, now_s: float) -> str | None:
        """Note the status ``msg``; return a line for the log when it is the first of another rig (else None).

        ``now_ns``: wall clock [ns]; ``now_s``: monotonic clock [s]."""
        rid = rig_of_status(str(msg.header.frame_id))
        if rid == self.rig_id:
            return None
        key = rid or f"{msg.header.frame_id or '?'} (no rig id)"
        live = bool(rid) and abs(now_ns - _stamp_ns(msg)) < LIVE_S * 1e9
        new = key not in self.peers
        self.peers[key] = Peer(key, str(msg.state_name), str(msg.test_id), float(msg.elapsed), float(msg.percent),
                               now_s, live)
        if not new:
            return None
        what = "another rig in this domain" if live else "a replayed (or untagged) rig status in this domain"
        return (f"{what}: {key} ({msg.state_name}, test {msg.test_id or '-'}); this rig is {self.rig_id}: one rig "
                "per domain, a test starts only while no other rig runs one")

    def active(self, now_s: float) -> str:
        """Why a test must not start now ("" = no other rig is running a test)."""
        for p in self.peers.values():
            if p.live and p.state_name in ACTIVE and now_s - p.received < FRESH_S:
                return (f"another rig is active in this domain: {p.rig_id} is running test {p.test_id} "
                        f"({p.percent:.0f} %)")
        return ""

    def must_yield(self, own_elapsed: float, now_s: float) -> str:
        """While this rig runs a test (``own_elapsed`` [s] in): the reason to abort it ("" = go on) -- another live
        rig runs a test that started earlier, or at the same moment with a smaller rig id."""
        for p in self.peers.values():
            if not (p.live and p.state_name in ACTIVE and now_s - p.received < FRESH_S):
                continue
            earlier = p.elapsed > own_elapsed + TIE_S
            tie = abs(p.elapsed - own_elapsed) <= TIE_S and p.rig_id < self.rig_id
            if earlier or tie:
                return (f"aborted: another rig, {p.rig_id}, is running test {p.test_id} in this domain and started "
                        f"{'first' if earlier else 'at the same moment'} (one rig per domain)")
        return ""

    def unheard(self, status_publishers: int) -> bool:
        """True while the graph shows more publishers of the status (``status_publishers``, this rig's included) than
        rigs heard of: one may be running a test this rig does not know about yet."""
        return status_publishers - 1 > len(self.peers)
