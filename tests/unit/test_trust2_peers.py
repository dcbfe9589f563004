"""One rig per domain, without DDS: a rig's identity in its description and status, and what it does when it hears
another rig (rig_sim.nodes.peers)."""

from __future__ import annotations

import time
from types import SimpleNamespace

from rig_sim.nodes import nodeutil
from rig_sim.nodes.peers import FRESH_S, RigPeers
from rig_sim.rig.description import RigParameters, TestSpec

NOW_NS = time.time_ns()


def status(frame_id: str, state: str = "running", elapsed: float = 1.0, test_id: str = "t", age_s: float = 0.0):
    sec, nsec = divmod(NOW_NS - int(age_s * 1e9), 1_000_000_000)
    return SimpleNamespace(header=SimpleNamespace(frame_id=frame_id, stamp=SimpleNamespace(sec=sec, nanosec=nsec)),
                           state_name=state, test_id=test_id, elapsed=elapsed, percent=10.0)


def test_the_tag_is_invisible_to_the_rig_parameters() -> None:
    rid = nodeutil.new_rig_id("/rig")
    assert rid.startswith("/rig#") and len(rid) == len("/rig#") + 8 and rid != nodeutil.new_rig_id("/rig")
    for text in ("taper: 0.2\n", "", "{}\n"):
        tagged = nodeutil.tag_rig(text, rid)
        assert nodeutil.rig_of_description(tagged) == rid
        assert RigParameters.from_yaml(tagged) == RigParameters.from_yaml(text)
        assert TestSpec(parameters_yaml=tagged).validate().rig() == RigParameters.from_yaml(text)
        assert nodeutil.tag_rig(tagged, "/rig#other") == nodeutil.tag_rig(text, "/rig#other")  # re-tagged once
    assert nodeutil.rig_of_description("taper: 0.2\n") == "" and nodeutil.rig_of_status("rig") == ""


def test_a_running_rig_blocks_a_start_until_its_status_goes_stale() -> None:
    peers = RigPeers("/rig#bbbbbbbb")
    assert peers.heard(status("/rig#bbbbbbbb"), NOW_NS, 0.0) is None  # its own status
    line = peers.heard(status("/rig#aaaaaaaa", test_id="first"), NOW_NS, 10.0)
    assert "another rig in this domain: /rig#aaaaaaaa" in line and "/rig#bbbbbbbb" in line
    assert peers.heard(status("/rig#aaaaaaaa"), NOW_NS, 10.1) is None  # said once
    assert "/rig#aaaaaaaa is running test" in peers.active(10.5)
    assert peers.active(10.1 + FRESH_S + 0.1) == ""  # it died: no status for 2 s
    peers.heard(status("/rig#aaaaaaaa", state="finished"), NOW_NS, 20.0)
    assert peers.active(20.1) == ""


def test_a_replayed_status_is_noted_never_obeyed() -> None:
    peers = RigPeers("/rig#bbbbbbbb")
    assert "replayed" in peers.heard(status("/rig#aaaaaaaa", age_s=60.0), NOW_NS, 0.0)
    assert "replayed" in peers.heard(status("rig"), NOW_NS, 0.0)  # an old bag's untagged status
    assert peers.active(0.1) == "" and peers.must_yield(0.0, 0.1) == ""


def test_of_two_tests_started_together_the_later_or_the_larger_id_yields() -> None:
    a, b = RigPeers("/rig#aaaaaaaa"), RigPeers("/rig#bbbbbbbb")
    a.heard(status("/rig#bbbbbbbb", elapsed=0.10), NOW_NS, 1.0)
    b.heard(status("/rig#aaaaaaaa", elapsed=0.12), NOW_NS, 1.0)
    assert a.must_yield(0.12, 1.1) == "" and "at the same moment" in b.must_yield(0.10, 1.1)
    c = RigPeers("/rig#00000000")  # started 3 s after b: yields although its id is smaller
    c.heard(status("/rig#bbbbbbbb", elapsed=3.5), NOW_NS, 1.0)
    assert "started first" in c.must_yield(0.5, 1.1)


def test_an_unheard_status_publisher_is_waited_for() -> None:
    peers = RigPeers("/rig#bbbbbbbb")
    assert not peers.unheard(1) and peers.unheard(2)
    peers.heard(status("/rig#aaaaaaaa", state="idle"), NOW_NS, 0.0)
    assert not peers.unheard(2)
