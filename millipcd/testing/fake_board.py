"""A stand-in IWR6843ISK on two pseudo-terminals, for tests and for trying ``hw record`` without a board.

It answers the CLI port like the out-of-box demo (echo, "Done" / "Error -1" / "not recognized", the
``mmwDemo:/>`` prompt; ``sensorStop`` when stopped is "Ignored") and, after ``sensorStart``, writes a
recorded data stream to the data port byte for byte. Linux/macOS only (``os.openpty``).
"""

from __future__ import annotations

import os
import select
import threading
import tty

from hardware.iwr6843 import PROMPT
from hardware.ticfg import ARG_COUNTS


class FakeBoard:
    """``FakeBoard(stream)``; ``.cli_port`` / ``.data_port`` are pty paths; ``.received`` the CLI lines.

    Args:
        stream: bytes sent on the data port after ``sensorStart``.
        reject: command names answered with "Error -1" (to test error handling).
        silent: never answer on the CLI port (a wrong or dead port).
        chunk: bytes per write on the data port.
    """

    def __init__(self, stream: bytes = b"", reject: tuple[str, ...] = (), silent: bool = False, chunk: int = 1024):
        self.stream, self.reject, self.silent, self.chunk = stream, set(reject), silent, chunk
        self.received: list[str] = []
        self.running = False
        self._fds = []
        self.cli_port, self._cli = self._pty()
        self.data_port, self._data = self._pty()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._serve_cli, daemon=True)]
        self._threads[0].start()

    def _pty(self):
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo or newline translation by the line discipline: bytes pass unchanged
        self._fds += [master, slave]
        return os.ttyname(slave), master

    def _write(self, fd, data: bytes):
        view = memoryview(data)
        while view and not self._stop.is_set():
            _, w, _ = select.select([], [fd], [], 0.05)
            if w:
                try:
                    n = os.write(fd, view)
                except OSError:
                    return
                view = view[n:]

    def _reply(self, line: str) -> str:
        name, *args = line.split()
        if name == "version":
            return "Platform                : xWR68xx\nmmWave SDK Version      : 03.06.02.00 (fake)\nDone"
        if name in self.reject:
            return "Error -1"
        if name not in ARG_COUNTS:
            return f"'{name}' is not recognized as a CLI command"
        if len(args) not in ARG_COUNTS[name]:
            return "Error -1"
        if name == "sensorStop" and not self.running:
            return "Ignored: Sensor is already stopped\nDone"
        if name == "sensorStart":
            self.running = True
            t = threading.Thread(target=self._write, args=(self._data, self.stream), daemon=True)
            self._threads.append(t)
            t.start()
        if name == "sensorStop":
            self.running = False
        return "Done"

    def _serve_cli(self):
        buf = b""
        while not self._stop.is_set():
            r, _, _ = select.select([self._cli], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self._cli, 4096)
            except OSError:
                return
            *lines, buf = buf.split(b"\n")
            for raw in lines:
                line = raw.decode(errors="replace").strip()
                if not line:
                    continue
                self.received.append(line)
                if not self.silent:
                    reply = self._reply(line).replace("\n", "\r\n")
                    self._write(self._cli, f"{line}\r\n{reply}\r\n{PROMPT}".encode())

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2)
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self._fds = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
