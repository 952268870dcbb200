"""A stand-in DCA1000EVM on loopback: its configuration port, and a data-port sender paced on what a
:class:`hardware.dca1000_udp.UdpRecorder` has received (not on the clock), so no datagram is lost to a
full receive buffer however slow the machine."""

from __future__ import annotations

import socket
import struct
import threading

from hardware.dca1000_udp import CMD, MAX_DATA, pack_packet

WINDOW = 32          # datagrams in flight: ~50 kB, well inside Linux's default 208 kB receive buffer
STALL_S = 60.0       # a receiver that takes nothing for this long has died: fail rather than hang


def send_paced(port: int, datagrams, recorder, window: int = WINDOW) -> None:
    """Send ``datagrams`` to 127.0.0.1:``port``, never more than ``window`` ahead of ``recorder`` (counted
    in ``recorder.datagrams``, from its value at the call), and return once it has taken all of them.
    RuntimeError if the recorder stops taking datagrams."""
    base = recorder.datagrams
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for k, d in enumerate(datagrams):
            if not recorder.wait_for_datagrams(base + k - window, STALL_S):
                raise RuntimeError(f"UDP recorder on port {port} stalled after {recorder.datagrams - base} datagrams")
            s.sendto(d, ("127.0.0.1", port))
        if not recorder.wait_for_datagrams(base + len(datagrams), STALL_S):
            raise RuntimeError(f"UDP recorder on port {port} stalled after {recorder.datagrams - base} datagrams")
    finally:
        s.close()


def data_packets(data: bytes) -> list[bytes]:
    """``data`` as the board's data-port datagrams (sequence numbers from 1)."""
    return [pack_packet(k + 1, a, data[a:a + MAX_DATA]) for k, a in enumerate(range(0, len(data), MAX_DATA))]


class FakeFpga:
    """A DCA1000 configuration port on 127.0.0.1 (``.addr``): answers every command (status 1 for those in
    ``fail``) and records them in ``.commands``. On ``record_start`` it streams ``data`` to ``recorder`` (a
    UdpRecorder, or a function returning the one that will be listening) paced on what it took, all of it
    before its reply: once ``Dca1000Control.start()`` returns the recorder holds the whole stream (give
    the control a ``timeout`` of :data:`STALL_S`). No port is chosen by hand: the recorder binds port 0
    and the fake sends to the port it got."""

    def __init__(self, recorder=None, data: bytes = b"", fail=()):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.addr = self.sock.getsockname()
        self.data, self.fail, self._recorder = data, set(fail), recorder
        self.commands: list[tuple[int, bytes]] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while True:
            msg, peer = self.sock.recvfrom(256)
            if not msg:                       # close(): the empty datagram it sends itself
                return
            head, code, size = struct.unpack_from("<3H", msg)
            self.commands.append((code, msg[6:6 + size]))
            if code == CMD["record_start"] and self.data:
                rec = self._recorder() if callable(self._recorder) else self._recorder
                send_paced(rec.port, data_packets(self.data), rec)
            status = 1 if code in self.fail else 0
            self.sock.sendto(struct.pack("<4H", 0xA55A, code, status, 0xEEAA), peer)

    def close(self):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b"", self.addr)
        self.thread.join()
        self.sock.close()
