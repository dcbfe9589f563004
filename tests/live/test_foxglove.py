"""The foxglove node, checked with a WebSocket client speaking Foxglove's protocol (``websockets``).

The protocol (foxglove.websocket.v1; the SDK serves it under the subprotocol name ``foxglove.sdk.v1``, the same
messages): the server sends ``serverInfo`` and ``advertise`` (JSON text), the client sends ``subscribe``, the
server sends binary ``MessageData`` frames: opcode 0x01, uint32 subscription id, uint64 log time [ns], payload.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rosproc

from rig_sim.bag import open_bag

pytestmark = [pytest.mark.dds, pytest.mark.slow]
websockets = pytest.importorskip("websockets")

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """A minimal Foxglove WebSocket client in a background thread: subscribes to ``topics`` as soon as they are
    advertised and keeps every message (log time [ns], decoded JSON) per topic."""

    def __init__(self, port: int, topics: list[str]) -> None:
        self.port, self.topics = port, topics
        self.messages: dict[str, list[tuple[int, dict]]] = {t: [] for t in topics}
        self.channels: dict[str, dict] = {}
        self.subscribed = threading.Event()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self) -> None:
        try:
            deadline = time.monotonic() + 30
            while True:
                try:
                    ws = await websockets.connect(f"ws://127.0.0.1:{self.port}", subprotocols=SUBPROTOCOLS,
                                                  max_size=None)
                    break
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    await asyncio.sleep(0.1)
            async with ws:
                assert ws.subprotocol in SUBPROTOCOLS
                subs: dict[int, str] = {}
                while not self._stop.is_set():
                    try:
                        frame = await asyncio.wait_for(ws.recv(), 0.2)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        msg = json.loads(frame)
                        if msg["op"] == "advertise":
                            new = []
                            for ch in msg["channels"]:
                                self.channels[ch["topic"]] = ch
                                if ch["topic"] in self.topics and ch["topic"] not in subs.values():
                                    sid = len(subs) + 1
                                    subs[sid] = ch["topic"]
                                    new.append({"id": sid, "channelId": ch["id"]})
                            if new:
                                await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                            if set(subs.values()) == set(self.topics):
                                self.subscribed.set()
                        continue
                    op, sid, log_time = struct.unpack_from("<BIQ", frame)
                    assert op == 0x01, op
                    self.messages[subs[sid]].append((log_time, json.loads(frame[13:])))
        except websockets.exceptions.ConnectionClosedOK:
            pass  # the server ended (the session is over)
        except BaseException as exc:  # reported to the test
            self.error = exc
            self.subscribed.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)


def _session(bag: Path, extra: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(rosproc.LIB / "session"), "--test", str(ROOT / "config/tests/step.yaml"),
                           "--set", "duration=2", "--output", str(bag), *extra],
                          capture_output=True, text=True, timeout=timeout)


def test_client_receives_every_sample_with_the_bags_values(tmp_path: Path, ros_domain: int) -> None:
    port = _free_port()
    node = rosproc.start("foxglove", {"port": port}, log=tmp_path / "foxglove.log")
    topics = ["/rig/actuator_state", "/suspension/sensors", "/suspension/state", "/rig/status"]
    client = FoxgloveClient(port, topics)
    try:
        assert client.subscribed.wait(40), (tmp_path / "foxglove.log").read_text()
        assert client.error is None, client.error
        ch = client.channels["/suspension/sensors"]
        assert ch["encoding"] == "json" and "acc_seat" in json.loads(ch["schema"])["properties"]
        bag = tmp_path / "step"
        # no summary: the session's summary is tested in test_trust2_session; here only what the client receives
        r = _session(bag, ["--no-summary"])
        assert r.returncode == 0, r.stdout + r.stderr
        with open_bag(bag) as b:
            streams = b.read_many(["/rig/actuator_state", "/suspension/sensors", "/suspension/state"])
        n = len(streams["/rig/actuator_state"])
        assert n == 2001
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(len(client.messages[t]) < len(streams[t]) for t in streams):
            time.sleep(0.1)
    finally:
        client.close()
        rosproc.stop(node)
    assert client.error is None, client.error
    for topic, s in streams.items():
        got = client.messages[topic]
        idx = np.array([m["index"] for _, m in got])
        assert len(got) == len(s), (topic, len(got), len(s))  # one message per sample, none lost or repeated
        assert np.array_equal(np.sort(idx), s.index), topic
        order = np.argsort(idx)
        log_times = np.array([got[i][0] for i in order])
        assert np.array_equal(log_times, s.t_ns), topic  # each message stamped with its sample's time
        for name, column in s.fields.items():
            if column.dtype == bool or name.endswith("geometry_model"):
                continue  # per-block flags are not per-sample data
            path = name.split(".")
            vals = []
            for i in order:
                v = got[i][1]
                for p in path:
                    v = v[p]
                vals.append(v)
            assert np.array_equal(np.asarray(vals, dtype=column.dtype), column), (topic, name)
    states = [m["state_name"] for _, m in client.messages["/rig/status"]]
    assert "running" in states and states[-1] == "finished", states


def test_session_foxglove_starts_the_live_view(tmp_path: Path, ros_domain: int) -> None:
    port = _free_port()
    client = FoxgloveClient(port, ["/rig/status", "/rig/test"])
    try:
        r = _session(tmp_path / "s", ["--foxglove", str(port), "--no-summary"])
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not client.messages["/rig/test"]:
            time.sleep(0.1)
    finally:
        client.close()
    assert r.returncode == 0, r.stdout + r.stderr
    assert "'foxglove': 0" in r.stdout  # started and ended cleanly with the session
    assert not (tmp_path / "s_summary").exists()  # --no-summary
    assert client.error is None, client.error
    assert client.messages["/rig/test"][-1][1]["profile"] == "step"
    assert any(m["state_name"] in ("running", "finished") for _, m in client.messages["/rig/status"])
    log = (tmp_path / "s_logs" / "foxglove.log").read_text()
    assert f"ws://127.0.0.1:{port}" in log
