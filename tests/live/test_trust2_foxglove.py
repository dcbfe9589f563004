"""The foxglove node takes every Foxglove client: a client asking for
``foxglove.websocket.v1`` connects (main: HTTP 400) and gets the same server info and channels as one asking for the
SDK's ``foxglove.sdk.v1``; a bad or busy port is one line and exit 2."""

from __future__ import annotations

import asyncio
import json
import re
import socket
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")
websockets = pytest.importorskip("websockets")

import rosproc  # noqa: E402


def _port_from_log(log: Path, timeout: float = 120.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(r"ws://127\.0\.0\.1:(\d+) \(subprotocols", log.read_text() if log.exists() else "")
        if m:
            return int(m[1])
        time.sleep(0.05)
    raise AssertionError(f"no server line in the foxglove log:\n{log.read_text()[-2000:]}")


async def _hello(port: int, subprotocol: str) -> tuple[str, dict, list[str]]:
    """(negotiated subprotocol, serverInfo, advertised topics) of a client asking for ``subprotocol``."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[subprotocol], open_timeout=30) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), 30))
        topics: list[str] = []
        while len(topics) < 5:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if msg.get("op") == "advertise":
                topics += [c["topic"] for c in msg["channels"]]
        return ws.subprotocol, info, topics


def test_both_subprotocols_connect(ros_domain, tmp_path: Path) -> None:
    log = tmp_path / "foxglove.log"
    node = rosproc.start("foxglove", {"port": 0}, log=log)
    try:
        port = _port_from_log(log)
        old = asyncio.run(_hello(port, "foxglove.websocket.v1"))
        new = asyncio.run(_hello(port, "foxglove.sdk.v1"))
    finally:
        code = rosproc.stop(node)
    assert old[0] == "foxglove.websocket.v1" and new[0] == "foxglove.sdk.v1"
    assert old[1]["op"] == new[1]["op"] == "serverInfo" and old[1]["name"] == new[1]["name"] == "rig_sim"
    assert sorted(old[2]) == sorted(new[2]) == sorted(["/rig/actuator_state", "/suspension/sensors",
                                                        "/suspension/state", "/rig/status", "/rig/test"])
    assert code == 0 and "Traceback" not in log.read_text()


@pytest.mark.parametrize("case", ["negative", "busy"])
def test_bad_or_busy_port_is_one_line_exit_2(ros_domain, tmp_path: Path, case: str) -> None:
    """Main: port:=-5 raised a traceback; a busy port showed only as session exit 1."""
    log = tmp_path / "foxglove.log"
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = -5 if case == "negative" else busy.getsockname()[1]
        node = rosproc.start("foxglove", {"port": port}, log=log)
        code = rosproc.wait_exit(node, 120.0)
    text = log.read_text().strip()
    assert code == 2 and text.startswith("foxglove: error: ") and len(text.splitlines()) == 1, (code, text)
    assert "port" in text and "Traceback" not in text
