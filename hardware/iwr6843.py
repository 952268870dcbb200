"""IWR6843ISK out-of-box demo over its two UARTs (pyserial).

The XDS110 on the board exposes two serial ports: the CLI ("user") port at 115200 baud, which takes the
.cfg commands and answers each with "Done" or an error, and the data port at 921600 baud, which only
sends (the TLV stream, hardware.tlv). Mixing them up is the most common failure, so a port that stays
silent gets an error that says so and names it.

    with Board("/dev/ttyUSB0", "/dev/ttyUSB1") as board:   # connect() on enter, stop()+close() on exit
        board.configure(TiCfg.read("profile.cfg"))          # every line sent and its reply checked
        board.start()
        frame = board.read_frame()                          # hardware.tlv.TlvFrame, or None on timeout
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import serial

from millipcd.errors import SetupError

from hardware.tlv import TlvFrame, TlvParser, times_path
from hardware.ticfg import TiCfg

PROMPT = "mmwDemo:/>"


class BoardError(SetupError):
    """The board did not answer, or answered with an error; the message names the port."""


class Board:
    """The demo's CLI and data ports. ``serial_for_url`` accepts device paths, ptys and ``loop://``."""

    def __init__(self, cli_port: str, data_port: str, cli_baud: int = 115200, data_baud: int = 921600,
                 timeout: float = 2.0):
        self.cli_port, self.data_port = cli_port, data_port
        self.cli_baud, self.data_baud = cli_baud, data_baud
        self.timeout = timeout
        self.cli = self.data = None
        self.version_lines: list[str] = []
        self._parser = TlvParser()
        self._pending: list[TlvFrame] = []
        self.started = False

    # ---- ports ---------------------------------------------------------------------------------
    def _open(self, port: str, baud: int, what: str):
        try:
            return serial.serial_for_url(port, baudrate=baud, timeout=0.05)
        except (serial.SerialException, OSError, ValueError) as e:
            raise BoardError(f"{port}: cannot open the {what} port ({e}); is the board plugged in, and is this "
                             "the right device?") from None

    def connect(self) -> "Board":
        """Open both ports and check that the CLI port answers (``version``)."""
        self.cli = self._open(self.cli_port, self.cli_baud, "CLI")
        self.data = self._open(self.data_port, self.data_baud, "data")
        try:
            self.version_lines = self.send("version")
        except BoardError as e:
            if "no reply" in str(e):
                raise BoardError(f"{self.cli_port}: no reply to 'version' at {self.cli_baud} baud within "
                                 f"{self.timeout} s: not the CLI port (the CLI port runs at 115200 baud, the data "
                                 f"port {self.data_port} at 921600 and never answers), or the demo is not "
                                 "flashed / the board is in flashing mode") from None
            raise
        return self

    def close(self):
        for p in (self.cli, self.data):
            if p is not None:
                try:
                    p.close()
                except (serial.SerialException, OSError):
                    pass
        self.cli = self.data = None

    def __enter__(self):
        return self.connect()

    def __exit__(self, *exc):
        try:
            if self.started and self.cli is not None:
                self.stop()
        except BoardError:
            pass
        finally:
            self.close()

    # ---- CLI ---------------------------------------------------------------------------------------
    def send(self, line: str, where: str = "") -> list[str]:
        """Send one command; return the reply lines. Raises BoardError on an error reply or no reply."""
        if self.cli is None:
            raise BoardError(f"{self.cli_port}: not connected")
        self.cli.reset_input_buffer()
        self.cli.write((line.strip() + "\n").encode())
        self.cli.flush()
        where = where or f"'{line.strip()}'"
        reply, buf, ignored = [], b"", False
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            buf += self.cli.read(self.cli.in_waiting or 1)
            *lines, buf = buf.split(b"\n")
            for raw in lines:
                text = raw.decode(errors="replace").replace(PROMPT, "").strip()
                if not text or text == line.strip():
                    continue  # the prompt, or the firmware's echo of the command
                reply.append(text)
                if text == "Done":
                    return reply
                low = text.lower()
                if low.startswith("error") or "not recognized" in low or low.startswith("invalid"):
                    raise BoardError(f"{self.cli_port}: {where} rejected by the board: {text}")
                if low.startswith("ignored"):
                    ignored = True  # e.g. sensorStop when already stopped; "Done" usually follows
        if ignored:
            return reply
        got = f" (got {reply[-1]!r})" if reply else ""
        raise BoardError(f"{self.cli_port}: no reply 'Done' to {where} within {self.timeout} s{got}")

    def configure(self, cfg) -> None:
        """Send a configuration (TiCfg, a .cfg path, or lines) line by line, except ``sensorStart``."""
        if isinstance(cfg, (str, Path)):
            cfg = TiCfg.read(cfg)
        if isinstance(cfg, TiCfg):
            items = [(c.text(), f"{cfg.source}:{c.line}") for c in cfg.commands if c.name]
        else:
            items = [(ln, f"line {i + 1}") for i, ln in enumerate(cfg) if ln.strip() and not ln.startswith("%")]
        for text, where in items:
            if text.split()[0] == "sensorStart":
                continue
            self.send(text, where=f"{where} '{text}'")

    def start(self) -> None:
        self._parser = TlvParser()
        self._pending = []
        if self.data is not None:
            self.data.reset_input_buffer()
        self.send("sensorStart")
        self.started = True

    def stop(self) -> None:
        self.send("sensorStop")
        self.started = False

    # ---- data ------------------------------------------------------------------------------------
    def read_data(self, max_bytes: int = 65536) -> bytes:
        """Whatever the data port has (waits up to ~50 ms for the first byte)."""
        if self.data is None:
            raise BoardError(f"{self.data_port}: not connected")
        return self.data.read(min(max_bytes, max(1, self.data.in_waiting)))

    def read_frame(self, timeout: float | None = None) -> TlvFrame | None:
        """Next packet from the data port (damaged ones included, see TlvFrame.damaged); None on timeout."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not self._pending and time.monotonic() < deadline:
            self._pending += self._parser.feed(self.read_data())
        return self._pending.pop(0) if self._pending else None


def record(board: Board, out, seconds: float | None = None, frames: int | None = None,
           idle_timeout: float | None = None, log=print, max_bytes: int | None = None,
           radar=None) -> dict:
    """Record the data port byte for byte to ``out`` and an index ``out.times.csv`` (end offset, host time
    [s] of each read). Stops after ``seconds``, after ``frames`` packets, after ``idle_timeout`` s without
    data, once ``max_bytes`` bytes are in (a read may take a few more), or on Ctrl-C. Returns the parser
    summary plus bytes and duration. ``radar``: the configuration the board runs, whose unambiguous range
    and speed bound the points counted (``TlvParser``)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    parser = TlvParser(radar=radar)
    n_bytes, t_start = 0, time.time()
    last_data = time.monotonic()
    with open(out, "wb") as f, open(times_path(out), "w", newline="") as ft:
        index = csv.writer(ft)
        index.writerow(["end_offset", "t"])
        try:
            while True:
                now = time.monotonic()
                if seconds is not None and time.time() - t_start >= seconds:
                    break
                if frames is not None and parser.frames >= frames:
                    break
                if max_bytes is not None and n_bytes >= max_bytes:
                    break
                if idle_timeout is not None and now - last_data >= idle_timeout:
                    break
                chunk = board.read_data()
                if not chunk:
                    continue
                last_data = now
                f.write(chunk)
                n_bytes += len(chunk)
                index.writerow([n_bytes, f"{time.time():.6f}"])
                parser.feed(chunk)
        except KeyboardInterrupt:
            log("stopped")
        parser.close()
    if n_bytes == 0:
        log(f"{board.data_port}: no data at {board.data_baud} baud: ports swapped, wrong baud rate, or the guiMonitor "
            "line of the cfg turns every output off?")
    s = {**parser.summary(), "bytes": n_bytes, "seconds": round(time.time() - t_start, 3), "output": str(out)}
    log(f"{out}: {n_bytes} bytes, {s['frames']} frames ({s['damaged']} damaged)")
    return s
