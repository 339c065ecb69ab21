"""Progress of long commands on stderr: a smooth tqdm bar on a terminal, plain lines elsewhere.

``progress(desc, total)`` is a context manager yielding ``update(n)``. When the stream is a
terminal it draws a tqdm bar; when it is not (a log file, a pipe) it writes one plain line
when the work starts, then one at most every ``interval_s`` wall seconds (default 5 s,
``SWARM_PROGRESS_INTERVAL_S`` changes it) while it advances, and one at the end::

    reproduce paper pso: 120/480 trials (25.0 %), 3.1 s elapsed, ~9.3 s left

``disable=True`` (``--no-progress``) writes nothing.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

DEFAULT_INTERVAL_S = 5.0


def interval_from_env() -> float:
    """SWARM_PROGRESS_INTERVAL_S, validated (default 5 s)."""
    raw = os.environ.get('SWARM_PROGRESS_INTERVAL_S', '')
    if not raw:
        return DEFAULT_INTERVAL_S
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not 0 < value <= 3600:
        raise ValueError(f'SWARM_PROGRESS_INTERVAL_S={raw!r} is not allowed: give seconds '
                         'in (0, 3600]')
    return value


class PlainProgress:
    """Plain progress lines for a stream that is not a terminal (time is handed in)."""

    def __init__(self, desc: str, total: int, unit: str, stream, interval_s: float, now: float):
        self.desc, self.total, self.unit, self.stream = desc, int(total), unit, stream
        self.interval_s = interval_s
        self.done = 0
        self.t0 = self.last = now
        self._write(now)

    def line(self, now: float) -> str:
        pct = 100.0 * self.done / self.total if self.total else 100.0
        elapsed = now - self.t0
        text = (f'{self.desc}: {self.done}/{self.total} {self.unit}s ({pct:.1f} %), '
                f'{elapsed:.1f} s elapsed')
        if 0 < self.done < self.total:
            text += f', ~{elapsed * (self.total - self.done) / self.done:.1f} s left'
        return text

    def _write(self, now: float) -> None:
        self.stream.write(self.line(now) + '\n')
        self.stream.flush()
        self.last = now

    def update(self, n: int = 1, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        self.done += int(n)
        if now - self.last >= self.interval_s and self.done < self.total:
            self._write(now)

    def close(self, now: float | None = None) -> None:
        self._write(time.monotonic() if now is None else now)


@contextlib.contextmanager
def progress(desc: str, total: int, unit: str = 'trial', disable: bool = False,
             stream=None, interval_s: float | None = None):
    """Yields ``update(n)``: a tqdm bar on a terminal, plain lines otherwise (module doc)."""
    stream = sys.stderr if stream is None else stream
    if disable:
        yield lambda n=1: None
        return
    if getattr(stream, 'isatty', lambda: False)():
        from tqdm import tqdm
        bar = tqdm(total=total, desc=desc, unit=unit, file=stream, dynamic_ncols=True,
                   mininterval=0.1, smoothing=0.1)
        try:
            yield bar.update
        finally:
            bar.close()
        return
    plain = PlainProgress(desc, total, unit, stream,
                          interval_from_env() if interval_s is None else interval_s,
                          time.monotonic())
    try:
        yield plain.update
    finally:
        plain.close()
