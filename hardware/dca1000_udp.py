"""Live DCA1000EVM capture over UDP: the raw data port (4098) -> ``adc_data.bin`` + a loss report.

Each UDP datagram on the data port is ``u32 sequence number (from 1) | u48 byte count (bytes the board
sent before this packet) | up to 1456 data bytes``, little-endian. The byte count places every packet in
the file, so reordered packets land where they belong and a lost packet leaves a hole that stays zero
(the file is written by seeking; holes read back as zeros). A frame is rarely a multiple of 1456 bytes,
so frames straddle packets: nothing here knows about frames; ``hardware.dca1000.AdcRecording`` cuts the
file into frames and drops a trailing partial one.

The board's address is fixed by its firmware: it sends from 192.168.33.180 to the host at 192.168.33.30;
bind ``host`` to the address of the interface it is plugged into (tests use 127.0.0.1).
``Dca1000Control`` speaks the configuration port (4096): each command is ``u16 0xA55A | u16 code |
u16 size | data | u16 0xEEAA`` and the board answers ``0xA55A | code | u16 status (0 = ok) | 0xEEAA``.
Start the UdpRecorder first, then ``connect()``, ``configure()``, ``start()``; then the radar.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from millipcd.errors import DeviceError

DATA_PORT = 4098
CONFIG_PORT = 4096
HOST_IP = "192.168.33.30"
BOARD_IP = "192.168.33.180"
MAX_DATA = 1456
PACKET_HEADER = 10  # 4-byte sequence number + 6-byte byte count


def pack_packet(seq: int, byte_count: int, data: bytes) -> bytes:
    """One data-port datagram (for senders in tests and replay tools)."""
    return struct.pack("<I", seq) + byte_count.to_bytes(6, "little") + data


def unpack_packet(datagram: bytes) -> tuple[int, int, bytes]:
    """(sequence number, byte count, data) of one datagram; ValueError if it is shorter than its header."""
    if len(datagram) < PACKET_HEADER:
        raise ValueError(f"datagram of {len(datagram)} bytes is shorter than the 10-byte header")
    return (struct.unpack_from("<I", datagram)[0], int.from_bytes(datagram[4:10], "little"), datagram[10:])


@dataclass
class LossReport:
    """What arrived. Packets lost after the last one received cannot be seen (the stream just ends).
    Start the recorder before the board starts recording: sequence numbers and byte counts begin there.

    Attributes:
        packets_received: distinct packets written.
        packets_lost: sequence numbers missing from 1 to the last received.
        lost_sequence_numbers: the first 1000 of them.
        out_of_order: packets that arrived after a later one.
        duplicates: packets received again (ignored).
        malformed: datagrams too short or inconsistent (ignored).
        bytes_in_file: file size [bytes] (the end of the furthest packet).
        zero_filled_bytes: bytes of the file no packet covered (left zero).
        first_sequence, last_sequence: range received.
    """

    packets_received: int = 0
    packets_lost: int = 0
    lost_sequence_numbers: list[int] = field(default_factory=list)
    out_of_order: int = 0
    duplicates: int = 0
    malformed: int = 0
    bytes_in_file: int = 0
    zero_filled_bytes: int = 0
    first_sequence: int | None = None
    last_sequence: int | None = None

    def to_json(self) -> str:
        return json.dumps(asdict(self))


class UdpRecorder:
    """Receive the data port into ``out``; the loss report goes to ``out.loss.json``.

    >>> rec = UdpRecorder("adc_data.bin", host="192.168.33.30")   # binds at once (port 0: any free port)
    >>> report = rec.run(idle_timeout=2.0)                        # until idle, a byte limit, or stop()
    """

    def __init__(self, out, host: str = HOST_IP, port: int = DATA_PORT, rcvbuf: int = 8 << 20):
        self.out = Path(out)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)  # bursts outrun Python briefly
        try:
            self.sock.bind((host, port))
        except OSError as e:
            self.sock.close()
            raise DeviceError(f"cannot listen on {host}:{port} for DCA1000 data ({e}); is this host's interface "
                          f"set to {HOST_IP}, and is no other capture (mmWave Studio) running?") from None
        self.port = self.sock.getsockname()[1]
        self._stop = False
        self.datagrams = 0                      # every datagram taken off the socket (runts, duplicates too)
        self._progress = threading.Condition()

    def stop(self):
        self._stop = True

    def wait_for_datagrams(self, n: int, timeout: float | None = None) -> bool:
        """Block until ``run`` has taken ``n`` datagrams off the socket (or ``timeout`` s passed: False).
        Lets a sender pace itself on what was received instead of on the clock."""
        with self._progress:
            return self._progress.wait_for(lambda: self.datagrams >= n, timeout)

    def run(self, idle_timeout: float | None = 2.0, max_bytes: int | None = None,
            duration: float | None = None) -> LossReport:
        """Receive until ``idle_timeout`` s without data (after the first packet), ``max_bytes`` of file, or
        ``duration`` s, or ``stop()``. Writes the file and its loss report; returns the report."""
        rep = LossReport()
        seen: set[int] = set()
        received_bytes = max_seq = 0
        self.sock.settimeout(0.05)
        t_start = time.monotonic()
        last = None
        self.out.parent.mkdir(parents=True, exist_ok=True)
        with open(self.out, "wb") as f:
            while not self._stop:
                now = time.monotonic()
                if duration is not None and now - t_start >= duration:
                    break
                if idle_timeout is not None and last is not None and now - last >= idle_timeout:
                    break
                if max_bytes is not None and rep.bytes_in_file >= max_bytes:
                    break
                try:
                    datagram = self.sock.recv(65536)
                except socket.timeout:
                    continue
                last = time.monotonic()
                with self._progress:
                    self.datagrams += 1
                    self._progress.notify_all()
                try:
                    seq, offset, data = unpack_packet(datagram)
                except ValueError:
                    rep.malformed += 1
                    continue
                if seq == 0 or len(data) > MAX_DATA:
                    rep.malformed += 1
                    continue
                if seq in seen:
                    rep.duplicates += 1
                    continue
                seen.add(seq)
                if seq < max_seq:
                    rep.out_of_order += 1
                max_seq = max(max_seq, seq)
                f.seek(offset)
                f.write(data)
                received_bytes += len(data)
                rep.bytes_in_file = max(rep.bytes_in_file, offset + len(data))
            f.truncate(rep.bytes_in_file)
        self.sock.close()
        rep.packets_received = len(seen)
        if seen:
            rep.first_sequence, rep.last_sequence = min(seen), max(seen)
            # the board numbers packets from 1 at record start: a lost first packet counts too
            lost = sorted(set(range(1, rep.last_sequence + 1)) - seen)
            rep.packets_lost, rep.lost_sequence_numbers = len(lost), lost[:1000]
        rep.zero_filled_bytes = rep.bytes_in_file - received_bytes
        Path(str(self.out) + ".loss.json").write_text(rep.to_json() + "\n")
        return rep


# Configuration-port command codes (DCA1000EVM user's guide).
CMD = {"reset_fpga": 0x01, "reset_radar": 0x02, "config_fpga": 0x03, "config_eeprom": 0x04, "record_start": 0x05,
       "record_stop": 0x06, "system_connect": 0x09, "system_error": 0x0A, "config_packet": 0x0B,
       "config_radar_mode": 0x0C, "read_fpga_version": 0x0E}
CMD_HEADER, CMD_FOOTER = 0xA55A, 0xEEAA


def pack_command(code: int, data: bytes = b"") -> bytes:
    return struct.pack("<3H", CMD_HEADER, code, len(data)) + data + struct.pack("<H", CMD_FOOTER)


def unpack_reply(datagram: bytes) -> tuple[int, int]:
    """(command code, status) of a reply; ValueError if it is not one."""
    if len(datagram) != 8:
        raise ValueError(f"reply of {len(datagram)} bytes, expected 8")
    head, code, status, foot = struct.unpack("<4H", datagram)
    if head != CMD_HEADER or foot != CMD_FOOTER:
        raise ValueError(f"reply framing {head:#06x}..{foot:#06x}, expected 0xa55a..0xeeaa")
    return code, status


class Dca1000Control:
    """The DCA1000's configuration port. Raises OSError naming the board's address when it is silent or
    refuses a command."""

    def __init__(self, host: str = HOST_IP, board: tuple[str, int] = (BOARD_IP, CONFIG_PORT),
                 port: int = CONFIG_PORT, timeout: float = 1.0):
        self.board = board
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as e:
            self.sock.close()
            raise DeviceError(f"cannot listen on {host}:{port} for DCA1000 replies ({e})") from None
        self.sock.settimeout(timeout)
        self.timeout = timeout

    def command(self, name: str, data: bytes = b"") -> int:
        """Send one command; return the board's status word (0) or raise OSError."""
        code = CMD[name]
        self.sock.sendto(pack_command(code, data), self.board)
        where = f"DCA1000 at {self.board[0]}:{self.board[1]}"
        try:
            while True:
                reply, _ = self.sock.recvfrom(64)
                try:
                    got, status = unpack_reply(reply)
                except ValueError:
                    continue  # not a reply (stray datagram): keep waiting
                if got == code:
                    break
        except (socket.timeout, ConnectionRefusedError):
            raise DeviceError(f"{where}: no reply to {name} within {self.timeout} s (cable, host IP {HOST_IP}, "
                          "power, or the SW2 switch set to 'ethernet'?)") from None
        if status != 0 and name != "read_fpga_version":  # the version command returns the version here
            raise DeviceError(f"{where}: {name} failed with status {status:#06x}")
        return status

    def connect(self) -> None:
        self.command("system_connect")

    def configure(self, lanes: int = 2, packet_delay_us: float = 25.0) -> None:
        """Raw mode, LVDS capture over ``lanes`` lanes, Ethernet streaming, 16-bit; packet size and delay."""
        lane_mode = {4: 1, 2: 2}[lanes]
        # logging mode raw (1), LVDS lane mode, transfer LVDS capture (1), capture to Ethernet (2),
        # 16-bit format (3), timer 30 s
        self.command("config_fpga", bytes([1, lane_mode, 1, 2, 3, 30]))
        delay = int(round(packet_delay_us * 1000 / 8))  # in 8 ns FPGA clock ticks
        self.command("config_packet", struct.pack("<3H", MAX_DATA + 16, delay, 0))

    def start(self) -> None:
        self.command("record_start")

    def stop(self) -> None:
        self.command("record_stop")

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
