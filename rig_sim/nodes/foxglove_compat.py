"""One WebSocket port for every Foxglove client: ``foxglove.websocket.v1`` and ``foxglove.sdk.v1``.

The Foxglove SDK's server (``foxglove.start_server``) speaks the Foxglove WebSocket protocol but accepts only the
subprotocol name ``foxglove.sdk.v1``; clients that ask for the protocol's published name ``foxglove.websocket.v1``
(Lichtblick, older Foxglove Studio, roslibjs-style clients) get HTTP 400. The messages are the same, so this front
accepts either name on the user's port and relays every frame, unchanged and in order, to and from its own
connection to the SDK server on a loopback port. Each client costs the relay of its frames (one message per
sample: ~3000 frames/s at 1 kHz for the three streams), and nothing while no client is connected.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from typing import Any

#: subprotocols offered to clients, in order of preference (the protocol's name first)
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
#: the only name the SDK's server accepts
SDK_SUBPROTOCOL = "foxglove.sdk.v1"


class CompatFront:
    """A WebSocket server on ``host:port`` (0: a free port, see :attr:`port`) relaying to the SDK server at
    ``127.0.0.1:upstream_port``; runs in its own thread.

    Raises:
        OSError: ``host:port`` cannot be served (in use, not an address of this machine, ...).
    """

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        self.upstream = f"ws://127.0.0.1:{upstream_port}"
        self.port = 0
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._run, args=(host, port), name="foxglove-compat", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise self._error

    def _run(self, host: str, port: int) -> None:
        asyncio.set_event_loop(self._loop)
        with contextlib.suppress(asyncio.CancelledError):
            self._loop.run_until_complete(self._serve(host, port))
        self._loop.close()

    async def _serve(self, host: str, port: int) -> None:
        from websockets.asyncio.server import serve

        self._stop = asyncio.Event()
        try:
            server = await serve(self._relay, host, port, subprotocols=list(SUBPROTOCOLS), max_size=None,
                                 compression=None)
        except OSError as exc:
            why = exc.strerror or str(exc).split(": ")[-1]
            self._error = OSError(exc.errno, f"ws://{host}:{port} cannot be served: {why} (the port is in use, or "
                                  "the host is no address of this machine? -p port:=N / -p host:=...)")
            self._ready.set()
            return
        self.port = int(next(iter(server.sockets)).getsockname()[1])
        self._ready.set()
        async with server:
            await self._stop.wait()

    async def _relay(self, client: Any) -> None:
        """One client: its own connection to the SDK server; frames copied both ways until either side closes."""
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        async with connect(self.upstream, subprotocols=[SDK_SUBPROTOCOL], max_size=None, compression=None) as sdk:

            async def pump(src: Any, dst: Any) -> None:
                with contextlib.suppress(ConnectionClosed):
                    async for frame in src:
                        await dst.send(frame)

            tasks = [asyncio.ensure_future(pump(client, sdk)), asyncio.ensure_future(pump(sdk, client))]
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in tasks:
                t.cancel()

    def stop(self) -> None:
        """Close the port and every relayed connection; returns when the thread has ended (at most 5 s)."""
        if self._stop is not None and self._loop.is_running():
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout=5.0)
