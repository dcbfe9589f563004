"""The HTML pages in a real browser: headless Debian Chromium loads each page from file with no console error, every
image decoded, and no network request.

Chromium is driven over the DevTools protocol (CDP) with the pinned ``websockets`` package: one page target,
Runtime / Log / Network / Page events collected while the page loads, then every ``<img>`` is decoded in the page.
When ``/usr/bin/chromium`` is missing the set-up installs Debian's package (``apt-get install -y chromium``, as root);
without root or apt the tests are skipped with the reason. Flags as this machine kind needs them
(``--headless --no-sandbox --disable-gpu``, background networking off, a fresh ``--user-data-dir``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

websockets = pytest.importorskip("websockets")
pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
                  "--remote-debugging-port=0", "--remote-allow-origins=*"]


def _chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("chromium is not installed and cannot be (needs root and apt-get): apt-get install chromium")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    r = subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], capture_output=True, text=True, env=env,
                       timeout=900)
    if r.returncode != 0:  # the package lists may be missing on a fresh machine
        subprocess.run(["apt-get", "update", "-q"], capture_output=True, text=True, env=env, timeout=600)
        r = subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], capture_output=True, text=True, env=env,
                           timeout=900)
    found = shutil.which("chromium")
    assert found, f"apt-get install chromium failed: {r.stdout[-2000:]}{r.stderr[-2000:]}"
    return found


@pytest.fixture(scope="module")
def chromium(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The DevTools URL of one headless Chromium for the module's pages (a browser start is seconds)."""
    with devtools(_chromium(), tmp_path_factory.mktemp("chromium")) as ws_url:
        yield ws_url


async def _load(ws_url: str, page: Path) -> dict:
    """Open ``page`` in a new target; return console errors, exceptions, requests and the images' state, once the
    page has loaded and its network has been idle (Chromium's ``networkIdle``: no request for 0.5 s)."""
    async with websockets.connect(ws_url, max_size=None) as ws:
        next_id = 0
        pending: dict[int, asyncio.Future] = {}
        events: list[dict] = []

        async def reader() -> None:
            async for raw in ws:
                msg = json.loads(raw)
                if "id" in msg and msg["id"] in pending:
                    pending.pop(msg["id"]).set_result(msg)
                elif "method" in msg:
                    events.append(msg)

        async def call(method: str, params: dict | None = None, session: str | None = None) -> dict:
            nonlocal next_id
            next_id += 1
            fut = asyncio.get_running_loop().create_future()
            pending[next_id] = fut
            cmd = {"id": next_id, "method": method, "params": params or {}}
            if session:
                cmd["sessionId"] = session
            await ws.send(json.dumps(cmd))
            res = await asyncio.wait_for(fut, 60)
            if "error" in res:
                raise RuntimeError(f"{method}: {res['error']}")
            return res.get("result", {})

        task = asyncio.create_task(reader())
        target = (await call("Target.createTarget", {"url": "about:blank"}))["targetId"]
        sid = (await call("Target.attachToTarget", {"targetId": target, "flatten": True}))["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            await call(f"{domain}.enable", session=sid)
        await call("Page.setLifecycleEventsEnabled", {"enabled": True}, session=sid)
        nav = await call("Page.navigate", {"url": page.resolve().as_uri()}, session=sid)

        def seen(name: str) -> bool:  # of this navigation's document (about:blank's events come first)
            return any(e["method"] == "Page.lifecycleEvent" and e["params"]["name"] == name
                       and e["params"]["frameId"] == nav["frameId"] and e["params"]["loaderId"] == nav["loaderId"]
                       for e in events)

        deadline = time.monotonic() + 60
        while not (seen("load") and seen("networkIdle")) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        loaded = any(e["method"] == "Page.loadEventFired" for e in events)
        idle = seen("networkIdle")
        js = ("Promise.all(Array.from(document.images).map(i => i.decode().then(() => true, () => false)))"
              ".then(ok => JSON.stringify(Array.from(document.images).map((i, k) => ({alt: i.alt, ok: ok[k], "
              "w: i.naturalWidth, h: i.naturalHeight, complete: i.complete}))))")
        imgs = await call("Runtime.evaluate", {"expression": js, "awaitPromise": True, "returnByValue": True},
                          session=sid)
        title = await call("Runtime.evaluate", {"expression": "document.title", "returnByValue": True}, session=sid)
        text = await call("Runtime.evaluate", {"expression": "document.body.innerText", "returnByValue": True},
                          session=sid)
        task.cancel()
    errors = [e["params"]["entry"] for e in events if e["method"] == "Log.entryAdded"
              and e["params"]["entry"]["level"] == "error"]
    errors += [e["params"] for e in events if e["method"] == "Runtime.consoleAPICalled"
               and e["params"]["type"] in ("error", "assert")]
    exceptions = [e["params"]["exceptionDetails"] for e in events if e["method"] == "Runtime.exceptionThrown"]
    requests = [e["params"]["request"]["url"] for e in events if e["method"] == "Network.requestWillBeSent"]
    return {"loaded": loaded, "idle": idle, "errors": errors, "exceptions": exceptions, "requests": requests,
            "images": json.loads(imgs["result"]["value"]), "title": title["result"].get("value", ""),
            "text": text["result"].get("value", "")}


@contextlib.contextmanager
def devtools(chromium_path: str, tmp: Path) -> Iterator[str]:
    """One headless Chromium (fresh profile) for the block: its DevTools websocket URL; each page gets its own
    target (tab), so what one page does is not seen on another."""
    profile = tmp / "chromium-profile"
    proc = subprocess.Popen([chromium_path, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        ws_url = None
        deadline = time.monotonic() + 60
        while ws_url is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line and proc.poll() is not None:
                break
            m = re.search(r"DevTools listening on (ws://\S+)", line)
            if m:
                ws_url = m.group(1)
        assert ws_url, f"chromium did not start its DevTools endpoint (exit {proc.poll()})"
        yield ws_url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def check_pages(ws_url: str, pages: list[Path]) -> dict[Path, dict]:
    """Load each page in the running Chromium, return what was seen per page."""
    return {p: asyncio.run(_load(ws_url, p)) for p in pages}


def _assert_clean(page: Path, seen: dict, min_images: int) -> None:
    assert seen["loaded"] and seen["idle"], f"{page}: no load event or the network never went idle"
    assert not seen["exceptions"], (page, seen["exceptions"])
    assert not seen["errors"], (page, seen["errors"])
    external = [u for u in seen["requests"] if not u.startswith(("file:", "data:"))]
    assert not external, (page, external)  # no network request
    imgs = seen["images"]
    assert len(imgs) >= min_images, (page, len(imgs))
    bad = [i for i in imgs if not (i["ok"] and i["complete"] and i["w"] > 0 and i["h"] > 0)]
    assert not bad, (page, bad)  # every image decoded
    assert all(i["alt"] and i["alt"] != "figure" for i in imgs), (page, [i["alt"] for i in imgs])
    raw = _raw_values(seen["text"])
    assert not raw, (page, raw)  # what a reader sees: no Python repr, no "None", no "-0"


#: a value that rounds to zero written with a minus sign, as a whole token
NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(?:\.0+)?(?:e[+-]?0+)?(?![\w.])")


def _raw_values(text: str) -> list[str]:
    """The pieces of a page's rendered text that are program output rather than a value for a reader."""
    found = [w for w in ("None", "nan") if re.search(rf"(?<!\w){w}(?!\w)", text)]
    found += ["{'"] if "{'" in text else []
    return found + NEGATIVE_ZERO.findall(text)


@pytest.fixture(scope="module")
def summary_page(tmp_path_factory: pytest.TempPathFactory):
    """(page, TestSummary) of a 3 s step test's bag, for the browser and the figure-label tests."""
    from analysis.summary import summarize
    from analysis.summary.write import save_summary
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.paths import config_dir
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import apply_overrides, load_test

    tmp = tmp_path_factory.mktemp("summary_page")
    spec = apply_overrides(load_test(config_dir() / "tests" / "step.yaml"), ["duration=3"])
    s = summarize(write_run_bag(run_test(spec, load_vehicle(None)), tmp / "step"))
    return save_summary(s, tmp / "step_summary"), s


def _report_page(tmp: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from test_analysis_report import NAMES, _campaign

    from analysis import paper as P
    from analysis import report as R

    X, Y = _campaign(120)
    tt = np.linspace(0, 5, 500)
    return R.build_report(tmp / "report" / "report.html", X, Y, NAMES, list(P.DEFAULT_OUTPUT_MAP.values()),
                          campaign_text="name: browser test\n", n_boot=100,
                          time_history=(tt, {"zs": 0.01 * np.sin(tt)}), window=(1.0, 5.0))


def test_summary_and_report_pages_in_headless_chromium(chromium: str, tmp_path: Path, summary_page) -> None:
    summary = summary_page[0]
    report = _report_page(tmp_path)
    seen = check_pages(chromium, [summary, report])
    _assert_clean(summary, seen[summary], 4)
    assert seen[summary]["title"].startswith("Rig test summary")
    _assert_clean(report, seen[report], 5)


def test_the_raw_value_check_can_fail() -> None:
    assert _raw_values("peak -0.000 m, p = None, {'a': 1}, nan") == ["None", "nan", "{'", "-0.000"]
    assert _raw_values("-0.010 m, −3 dB, Nonexistent, 10-0 ") == []


def test_summary_figure_labels_never_overlap(summary_page) -> None:
    """From the figure's own text extents: no two mode labels of the transmissibility plot share a pixel."""
    from analysis.summary.figures import frf_axes

    s = summary_page[1]
    fig = frf_axes(s)
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for a in fig.axes for t in a.texts]
    assert len(boxes) == len(s.modes) >= 2
    assert not [(i, j) for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]


def test_the_check_catches_a_broken_page(chromium: str, tmp_path: Path) -> None:
    """The checks can fail: a console error, an undecodable image and a network request are all seen."""
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><head><title>bad</title></head><body>"
                   "<img alt='broken' src='data:image/png;base64,AAAA'>"
                   "<img alt='remote' src='http://127.0.0.1:9/x.png'>"
                   "<script>console.error('boom')</script></body></html>")
    seen = check_pages(chromium, [bad])[bad]
    assert any("boom" in json.dumps(e) for e in seen["errors"])
    assert any(u.startswith("http://127.0.0.1:9/") for u in seen["requests"])
    assert [i["ok"] for i in seen["images"]] == [False, False]
