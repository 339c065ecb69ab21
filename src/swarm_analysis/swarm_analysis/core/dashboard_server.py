"""The dashboard's web server: the page and its live updates over a WebSocket (aiohttp).

aiohttp (pinned in requirements.txt) serves the page's files from ``swarm_analysis/web`` (all
shipped with the package: the page needs no internet) and one WebSocket per open page. It runs
its own asyncio loop in a daemon thread, so a node keeps spinning its rclpy executor as always;
the two meet only in a thread-safe ``TrialView``.

Routes:
    GET /            the page (index.html); /static/<file> its script and style
    GET /state.json  the current snapshot (TrialView.snapshot) as JSON
    GET /ws          WebSocket: the server sends a ``snapshot`` on connect, then a ``frame``
                     every ``period_s`` (only what changed); the page may send
                     {"cmd": "play" | "pause" | "speed" | "seek", "value": x} (replay only:
                     ``on_command``); a refused command is answered with {"type": "error"}.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
import threading
import time
from typing import Callable

WEB_DIR = Path(__file__).resolve().parent.parent / 'web'
STATIC_FILES = {'dashboard.js': 'text/javascript', 'dashboard.css': 'text/css'}


def dumps(doc) -> str:
    """Compact JSON; NaN / inf are refused (events carry None instead)."""
    return json.dumps(doc, separators=(',', ':'), allow_nan=False)


class DashboardServer:
    """Serve ``view`` (a TrialView, or anything with ``snapshot()`` and ``frame(cursor)``).

    ``on_tick(wall_s)`` runs in the server's thread before every frame round (a replay's
    clock); ``on_command(dict)`` takes the page's controls (None: commands are refused).
    """

    def __init__(self, view, host: str = '127.0.0.1', port: int = 8080,
                 period_s: float = 0.1, on_tick: Callable | None = None,
                 on_command: Callable | None = None):
        if not 0 <= int(port) <= 65535:
            raise ValueError(f'port={port} is out of range: must be in [0, 65535] (0 = any)')
        if not 0.01 <= period_s <= 10:
            raise ValueError(f'period_s={period_s} is out of range: must be in [0.01, 10]')
        self.view, self.host, self.port, self.period_s = view, host, int(port), period_s
        self.on_tick, self.on_command = on_tick, on_command
        self.clients = 0
        self.frames_sent = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    @property
    def url(self) -> str:
        """Address of the page."""
        return f'http://{self.host}:{self.port}/'

    def start(self, timeout_s: float = 10.0) -> str:
        """Start serving in a daemon thread; returns the page's URL (the bound port if 0).

        Raises OSError when the address cannot be bound (e.g. the port is in use).
        """
        self._thread = threading.Thread(target=self._run, name='dashboard-http', daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise OSError(f'dashboard server did not start within {timeout_s} s')
        if self._error is not None:
            raise OSError(f'cannot serve the dashboard on {self.host}:{self.port}: '
                          f'{self._error}') from self._error
        return self.url

    def stop(self, timeout_s: float = 5.0) -> None:
        """Close every page's connection and the server, and join the thread."""
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout_s)

    # the server's thread ------------------------------------------------------------------

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._serve())
        except BaseException as exc:    # reported to start(); the thread ends
            self._error = exc
            self._ready.set()
        finally:
            loop.close()

    async def _serve(self) -> None:
        from aiohttp import web

        self._stop = asyncio.Event()
        app = web.Application()
        app.router.add_get('/', self._index)
        app.router.add_get('/static/{name}', self._static)
        app.router.add_get('/state.json', self._state)
        app.router.add_get('/ws', self._ws)
        runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        await site.start()
        self.port = runner.addresses[0][1]
        self._ready.set()
        ticker = asyncio.ensure_future(self._tick())
        try:
            await self._stop.wait()
        finally:
            ticker.cancel()
            await runner.cleanup()

    async def _tick(self) -> None:
        while True:
            if self.on_tick is not None:
                self.on_tick(time.monotonic())
            await asyncio.sleep(self.period_s)

    async def _index(self, request):
        from aiohttp import web
        return web.FileResponse(WEB_DIR / 'index.html',
                                headers={'Cache-Control': 'no-store'})

    async def _static(self, request):
        from aiohttp import web
        name = request.match_info['name']
        if name not in STATIC_FILES:
            raise web.HTTPNotFound()
        return web.FileResponse(WEB_DIR / name, headers={
            'Content-Type': STATIC_FILES[name], 'Cache-Control': 'no-store'})

    async def _state(self, request):
        from aiohttp import web
        doc, _ = self.view.snapshot()
        return web.Response(text=dumps(doc), content_type='application/json')

    async def _ws(self, request):
        from aiohttp import web, WSMsgType

        ws = web.WebSocketResponse(heartbeat=30.0)
        await ws.prepare(request)
        self.clients += 1
        sender = asyncio.ensure_future(self._send(ws))
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    cmd = json.loads(msg.data)
                    if self.on_command is None:
                        raise ValueError('this dashboard is live: it takes no commands')
                    if not isinstance(cmd, dict):
                        raise ValueError(f'command {cmd!r} is not an object')
                    self.on_command(cmd)
                except (ValueError, TypeError) as exc:
                    await ws.send_str(dumps({'type': 'error', 'error': str(exc)}))
        finally:
            sender.cancel()
            self.clients -= 1
        return ws

    async def _send(self, ws) -> None:
        doc, cursor = self.view.snapshot()
        try:
            await ws.send_str(dumps(doc))
            while not ws.closed:
                await asyncio.sleep(self.period_s)
                doc, cursor = self.view.frame(cursor)
                await ws.send_str(dumps(doc))
                self.frames_sent += 1
        except (ConnectionError, RuntimeError):
            pass
