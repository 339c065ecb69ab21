"""A real headless Chromium, driven over its DevTools protocol (aiohttp's WebSocket client).

``Browser(url, procs, workdir)`` starts Debian's ``chromium`` with a fresh profile on ``url``;
``evaluate(js)`` returns the value of a JavaScript expression in the page, ``screenshot(path)``
writes a PNG of it. ``find_chromium()`` fails the test with the reason and the fix when no
Chromium is installed (scripts/setup.sh installs it as root; never a silent skip).
"""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
from pathlib import Path
import shutil
import tempfile
import time
import urllib.request

import pytest

FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--window-size=1400,1000', '--remote-debugging-port=0',
         '--remote-allow-origins=*')


def find_chromium() -> str:
    for name in ('chromium', 'chromium-browser'):
        exe = shutil.which(name)
        if exe:
            return exe
    pytest.fail('this test drives a real headless Chromium and none is installed: run '
                "`bash scripts/setup.sh` as root (it installs Debian's chromium package with "
                'apt-get), or `apt-get install chromium`')


class Browser:
    """One Chromium process on one page."""

    def __init__(self, url: str, procs, workdir: Path, timeout_s: float = 60.0):
        Path(workdir).mkdir(parents=True, exist_ok=True)
        profile = Path(tempfile.mkdtemp(prefix='chromium-profile-', dir=workdir))  # fresh
        self._procs = procs
        self.log = open(Path(workdir) / 'chromium.log', 'w')
        self.proc = procs.start([find_chromium(), *FLAGS, f'--user-data-dir={profile}', url],
                                stdout=self.log, stderr=self.log)
        port_file = profile / 'DevToolsActivePort'
        end = time.monotonic() + timeout_s
        while not (port_file.exists() and port_file.read_text().strip()):
            if self.proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f'chromium did not open its DevTools port (exit '
                                   f'{self.proc.poll()}); see {self.log.name}')
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        ws_url = None
        while ws_url is None:
            try:
                with urllib.request.urlopen(f'http://127.0.0.1:{port}/json/list',
                                            timeout=10) as r:
                    pages = [t for t in json.load(r) if t.get('type') == 'page']
            except OSError:
                pages = []      # the port is written just before it listens
            if pages:
                ws_url = pages[0]['webSocketDebuggerUrl']
            elif time.monotonic() > end:
                raise RuntimeError('chromium shows no page')
            else:
                time.sleep(0.1)
        self._loop = asyncio.new_event_loop()
        self._ids = itertools.count(1)
        self._session, self._ws = self._loop.run_until_complete(self._connect(ws_url))

    async def _connect(self, ws_url):
        import aiohttp
        session = aiohttp.ClientSession()
        ws = await session.ws_connect(ws_url, max_msg_size=0)
        return session, ws

    async def _call(self, method: str, params: dict) -> dict:
        i = next(self._ids)
        await self._ws.send_str(json.dumps({'id': i, 'method': method, 'params': params}))
        while True:
            msg = json.loads((await self._ws.receive(timeout=60)).data)
            if msg.get('id') == i:
                if 'error' in msg:
                    raise RuntimeError(f'{method}: {msg["error"]}')
                return msg['result']

    def call(self, method: str, **params) -> dict:
        return self._loop.run_until_complete(self._call(method, params))

    def evaluate(self, expression: str):
        res = self.call('Runtime.evaluate', expression=expression, returnByValue=True)
        if 'exceptionDetails' in res:
            raise RuntimeError(f'{expression}: {res["exceptionDetails"]}')
        return res['result'].get('value')

    def screenshot(self, path: Path) -> Path:
        data = self.call('Page.captureScreenshot', format='png')['data']
        Path(path).write_bytes(base64.b64decode(data))
        return Path(path)

    def close(self) -> None:
        async def _close():
            await self._ws.close()
            await self._session.close()
        self._loop.run_until_complete(_close())
        self._loop.close()
        self._procs.stop(self.proc)
        self.log.close()
