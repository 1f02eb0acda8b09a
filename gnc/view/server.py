"""The live view's local web server (``websockets``, one asyncio loop in a daemon thread).

One port serves the page (the files of ``gnc/view/static``: no CDN, works offline), the scene
and the frame rows so far over HTTP, and new rows over a WebSocket:

- ``GET /`` and ``GET /<file>``: the page's HTML, JavaScript and CSS;
- ``GET /api/scene``: the `gnc.view.scene.Scene` JSON plus the status;
- ``GET /api/rows?from=N``: frame rows ``N..`` as little-endian float64, row-major;
- ``WS /ws?from=N``: the same rows (binary messages), then every new batch as it arrives, and
  ``{"type": "status"}`` / ``{"type": "scene"}`` text messages.

Bound to 127.0.0.1 unless told otherwise. A live source (`gnc.view.feed.SimTap`,
`gnc.view.feed.HardwareTap`) is drained every `PUMP_S`; a browser that reads too slowly has
its oldest pending batches dropped and counted, so neither the loop nor the other browsers
wait for it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import mimetypes
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import parse_qs, urlsplit

import numpy as np

from gnc.errors import ArgumentError, DependencyError
from gnc.view.scene import Scene

__all__ = ["PUMP_S", "STATIC_DIR", "LiveSource", "ViewServer"]

log = logging.getLogger(__name__)

#: Folder of the page's files (package data).
STATIC_DIR = Path(__file__).resolve().parent / "static"
#: Seconds between two drains of a live source.
PUMP_S = 0.04
#: Pending batches per browser before the oldest is dropped.
_CLIENT_QUEUE = 256
#: Rows kept for browsers that connect later (the oldest are forgotten beyond).
_HISTORY_ROWS = 200_000


class LiveSource(Protocol):
    """What the server drains: `take` returns new frame rows; ``feed.n_dropped`` counts."""

    scene: Scene

    def take(self) -> np.ndarray: ...


class ViewServer:
    """Serve the page and stream frame rows (module docstring).

    Parameters
    ----------
    host : str
        Interface to bind (default the loopback only).
    port : int
        TCP port (0: any free port; `url` tells which).
    """

    def __init__(self, *, host: str = "127.0.0.1", port: int = 0) -> None:
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ArgumentError(f"port must be in 0..65535, got {port!r}")
        self.host, self.port = host, port
        self._scene: dict[str, Any] | None = None
        self._ncols = 0
        self._chunks: list[np.ndarray] = []
        self._start = 0  # absolute index of the first kept row
        self._n = 0  # rows received in total
        self._source: LiveSource | None = None
        self._status: dict[str, Any] = {"type": "status", "live": False, "done": False,
                                        "dropped": 0}  # fmt: skip
        self._clients: set[asyncio.Queue] = set()
        self._client_drops = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._files = {p.name: p for p in STATIC_DIR.iterdir() if p.is_file()}

    # -- public, thread-safe ----------------------------------------------------------------
    @property
    def url(self) -> str:
        """``http://host:port/`` of the running server."""
        return f"http://{self.host}:{self.port}/"

    def start(self) -> str:
        """Start the server thread; returns `url` once it listens."""
        if self._thread is not None:
            return self.url
        try:
            import websockets  # noqa: F401
        except ImportError:
            raise DependencyError(
                "the live view needs websockets (the view extra): pip install 'basin-gnc[view]'"
            ) from None
        self._thread = threading.Thread(target=self._run, name="gnc-view", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise ArgumentError(f"cannot serve on {self.host}:{self.port}: {self._error}")
        return self.url

    def stop(self) -> None:
        """Stop serving (idempotent)."""
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(5.0)
        self._thread = None

    def show(self, scene: Scene, rows: np.ndarray | None = None, *, done: bool = True) -> None:
        """Show a whole run (a replay): its scene and every frame row."""
        self._call(self._set_scene, scene.to_json())
        if rows is not None and len(rows):
            self._call(self._add_rows, np.ascontiguousarray(rows, dtype="<f8"))
        self._call(self._set_status, {"live": False, "done": done})

    def attach(self, source: LiveSource) -> None:
        """Stream a live source (drained every `PUMP_S` from the server's thread)."""
        self._call(self._set_scene, source.scene.to_json())
        self._source = source
        self._call(self._set_status, {"live": True, "done": False})

    def finish(self, metrics: Mapping[str, Any] | None = None) -> None:
        """The live run ended: drain the source a last time, show ``metrics`` (a panel of
        `gnc.view.panel`) and mark the run done."""
        self._call(self._finish, None if metrics is None else dict(metrics))

    @property
    def n_rows(self) -> int:
        """Frame rows received so far."""
        return self._n

    @property
    def dropped(self) -> int:
        """Ticks the live source dropped plus batches dropped for slow browsers."""
        src = self._source
        feed = getattr(src, "feed", None)
        return (0 if feed is None else int(feed.n_dropped)) + self._client_drops

    # -- inside the loop --------------------------------------------------------------------
    def _call(self, fn: Any, *args: Any) -> None:
        """Run ``fn(*args)`` in the server's loop and wait for it (a page that asks right after
        `show` returns gets the new state)."""
        if self._loop is None or not self._loop.is_running():
            fn(*args)  # not started (or stopped): set the state directly
            return
        done = threading.Event()

        def run() -> None:
            try:
                fn(*args)
            finally:
                done.set()

        self._loop.call_soon_threadsafe(run)
        done.wait(10.0)

    def _set_scene(self, scene: dict[str, Any]) -> None:
        self._scene = scene
        self._ncols = len(scene["columns"])
        self._chunks, self._start, self._n = [], 0, 0
        self._broadcast(json.dumps(scene))

    def _set_status(self, fields: Mapping[str, Any]) -> None:
        self._status.update(fields)
        self._broadcast(self._status_text())

    def _status_text(self) -> str:
        return json.dumps({**self._status, "dropped": self.dropped, "rows": self._n})

    def _add_rows(self, rows: np.ndarray) -> None:
        if rows.ndim != 2 or rows.shape[1] != self._ncols:
            raise ArgumentError(f"frame rows must be (n, {self._ncols}), got {rows.shape}")
        self._chunks.append(rows)
        self._n += rows.shape[0]
        kept = self._n - self._start
        while kept - self._chunks[0].shape[0] >= _HISTORY_ROWS:
            kept -= self._chunks[0].shape[0]
            self._start += self._chunks.pop(0).shape[0]
        self._broadcast(rows.tobytes())

    def _rows_from(self, first: int) -> bytes:
        first = max(first, self._start)
        if first >= self._n or not self._chunks:
            return b""
        allrows = np.concatenate(self._chunks) if len(self._chunks) > 1 else self._chunks[0]
        if len(self._chunks) > 1:
            self._chunks = [allrows]  # one array from now on
        return allrows[first - self._start :].tobytes()

    def _finish(self, metrics: dict[str, Any] | None) -> None:
        self._pump_once()
        if metrics is not None and self._scene is not None:
            self._scene["metrics"] = metrics
            self._broadcast(json.dumps({"type": "metrics", "metrics": metrics}))
        self._set_status({"live": False, "done": True})

    def _broadcast(self, message: str | bytes) -> None:
        for q in self._clients:
            if q.full():
                q.get_nowait()
                self._client_drops += 1
            q.put_nowait(message)

    def _pump_once(self) -> None:
        src = self._source
        if src is None:
            return
        rows = src.take()
        if rows.shape[0]:
            self._add_rows(np.ascontiguousarray(rows, dtype="<f8"))

    async def _pump(self) -> None:
        last_status = ""
        while True:
            await asyncio.sleep(PUMP_S)
            if self._source is not None and self._status.get("live"):
                self._pump_once()
                text = self._status_text()
                if text != last_status:
                    self._broadcast(text)
                    last_status = text

    # -- HTTP and WebSocket -----------------------------------------------------------------
    def _process_request(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        parts = urlsplit(request.path)
        if parts.path == "/ws":
            return None  # the WebSocket handshake
        if parts.path == "/api/scene":
            doc = {**(self._scene or {"type": "scene", "columns": []}),
                   "status": json.loads(self._status_text())}  # fmt: skip
            body, ctype = json.dumps(doc).encode(), "application/json"
        elif parts.path == "/api/rows":
            body, ctype = self._rows_from(_from(parts.query)), "application/octet-stream"
        else:
            name = "index.html" if parts.path in ("/", "") else parts.path.lstrip("/")
            path = self._files.get(name)
            if path is None:
                return connection.respond(404, f"no such file {parts.path}\n")
            body = path.read_bytes()
            ctype = mimetypes.guess_type(name)[0] or "application/octet-stream"
            if ctype.startswith("text/") or ctype.endswith("javascript"):
                ctype += "; charset=utf-8"
        headers = Headers(
            [("Content-Type", ctype), ("Content-Length", str(len(body))),
             ("Cache-Control", "no-store"), ("Connection", "close")]
        )  # fmt: skip
        return Response(200, "OK", headers, body)

    async def _handler(self, ws: Any) -> None:
        q: asyncio.Queue = asyncio.Queue(_CLIENT_QUEUE)
        first = _from(urlsplit(ws.request.path).query)
        if self._scene is not None:
            await ws.send(json.dumps(self._scene))
        data = self._rows_from(first)
        if data:
            await ws.send(data)
        await ws.send(self._status_text())
        self._clients.add(q)
        closed = asyncio.ensure_future(ws.wait_closed())
        try:
            while True:
                get = asyncio.ensure_future(q.get())
                await asyncio.wait({get, closed}, return_when=asyncio.FIRST_COMPLETED)
                if closed.done():  # the browser went away, or the server stops
                    get.cancel()
                    break
                await ws.send(get.result())
        except Exception as exc:  # a send to a browser that went away: forget it
            log.debug("view client closed: %s", exc)
        finally:
            self._clients.discard(q)
            closed.cancel()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported by start() (bind errors) or logged
            self._error = exc
            self._ready.set()
            if not isinstance(exc, OSError):
                log.exception("view server failed")

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._stop = asyncio.Event()
        async with serve(
            self._handler, self.host, self.port, process_request=self._process_request,
            max_size=2**16, compression=None, write_limit=2**22,
        ) as server:  # fmt: skip
            sock = next(iter(server.sockets))
            self.port = int(sock.getsockname()[1])
            self._loop = asyncio.get_running_loop()
            pump = asyncio.create_task(self._pump())
            self._ready.set()
            await self._stop.wait()
            for _ in range(100):  # let the browsers receive what is queued (at most 2 s)
                if all(q.empty() for q in self._clients):
                    break
                await asyncio.sleep(0.02)
            pump.cancel()


def _from(query: str) -> int:
    try:
        return max(0, int(parse_qs(query).get("from", ["0"])[0]))
    except ValueError:
        return 0
