"""Start and stop real processes for system tests: every process is stopped, by its id."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import time

ROOT = Path(__file__).resolve().parents[1]


class Procs:
    """Processes started in their own process groups; ``stop_all`` ends every one."""

    def __init__(self):
        self._procs: list[subprocess.Popen] = []

    def start(self, cmd: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.PIPE)
        kwargs.setdefault('text', True)
        p = subprocess.Popen(cmd, start_new_session=True, **kwargs)
        self._procs.append(p)
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 5.0) -> None:
        """SIGINT the process group, then SIGTERM, then SIGKILL; always reaps."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if p.poll() is not None:
                break
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                break
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        # the group may still hold children of a process that exited first
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        if p.poll() is None:
            p.wait(2.0)

    def stop_all(self) -> None:
        for p in reversed(self._procs):
            self.stop(p)


def wait_until(pred, timeout: float, interval: float = 0.05) -> bool:
    """Poll ``pred`` until it is true or ``timeout`` (s) passes; return its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(interval)
    return bool(pred())


def read_bag(path: Path):
    """A bag read with rosbags alone: (types by topic, messages by topic, offered QoS by topic)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        msgs: dict = {}
        for conn, _, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    return types, msgs, qos


class BusyCores:
    """One CPU-bound process per core while the ``with`` block runs (a busy machine).

    Each is a plain ``python -c 'while True: pass'`` at normal priority, started in its own
    session and stopped by its pid (SIGKILL) when the block ends, whatever happened in it.
    """

    def __init__(self, n: int | None = None):
        self.n = n or os.cpu_count() or 1
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> BusyCores:
        import sys
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                                               start_new_session=True))
        return self

    def __exit__(self, *exc) -> bool:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(10)
        return False
