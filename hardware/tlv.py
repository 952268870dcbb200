"""Out-of-box demo UART data stream (mmWave SDK 3.x) -> frames of points, robust to lost and corrupted bytes.

Packet layout (little-endian)::

    magic   8 bytes   02 01 04 03 06 05 08 07
    header  8 x u32   version, totalPacketLen (bytes, header included), platform, frameNumber,
                      timeCpuCycles, numDetectedObj, numTLVs, subFrameNumber
    TLVs    numTLVs x (u32 type, u32 length of the value in bytes, value)

TLV types decoded here: 1 detected points (numDetectedObj x float32 x, y, z [m], doppler [m/s], TI frame),
2 range profile and 3 noise profile (u16 per range bin: log2 magnitude summed over antennas, Q9), 6 stats
(6 x u32), 7 side info (numDetectedObj x int16 snr, noise [0.1 dB]); other types are skipped and listed.

Robustness: UART loss at 921600 baud is real (see the shared recording in
``../shared/testdata/real_captures/iwr6843isk_uart_syncloss_juhasch``): bytes vanish inside a packet, so
its TLV headers turn to garbage and the next packet's magic word shows up inside this one. The parser
therefore (a) ends a packet early at the next magic word found inside its declared length and resyncs
there, (b) rejects a header whose lengths are absurd, (c) rejects a TLV that overruns the packet or whose
length disagrees with numDetectedObj, and keeps every TLV decoded before the damage. A damaged packet is
still reported (``damaged`` set, ``problems`` saying why). Every step consumes at least one byte or waits
for more input, so it never loops forever; any input at all parses without an exception.

Plausibility: bytes lost inside the points TLV shift floats by a byte or two, which turns them into
absurd values (y = -5.4e8 m, speeds of 1e23 m/s in the shared recording) while the TLV's length still
agrees. A point beyond the radar's unambiguous range, faster than its unambiguous speed, with a
non-zero value below 1e-20 (a denormal: float bytes out of place), or (with side info) with an SNR
outside [0, 150] dB is therefore dropped, counted (``TlvFrame.dropped_points``, the
parser's ``dropped_points``) and named in ``problems``; it is never passed on as a detection. The limits
come from the radar's configuration (``TlvParser(radar=...)``, ``hw parse-uart --cfg``) or default to
100 m and 100 m/s, beyond any IWR6843ISK profile.

Points are converted once, here, from TI's frame (x right, y forward/boresight, z up) to the radar frame
of docs/ARCHITECTURE.md (+x boresight, +y left, +z up): ``x, y, z = y_ti, -x_ti, z_ti`` (``ti_to_radar_frame``);
``radar_to_ti_frame`` undoes it (``hw parse-uart --ti-frame``), ``frames_to_cloud`` makes one cloud of frames.
"""

from __future__ import annotations

import ast
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAGIC = bytes.fromhex("0201040306050807")
HEADER = struct.Struct("<8s8I")  # magic + 8 fields, 40 bytes
TLV_HEADER = struct.Struct("<2I")
HEADER_FIELDS = ("version", "total_packet_len", "platform", "frame_number", "time_cpu_cycles",
                 "num_detected_obj", "num_tlvs", "subframe_number")
TLV_POINTS, TLV_RANGE_PROFILE, TLV_NOISE_PROFILE, TLV_STATS, TLV_SIDE_INFO = 1, 2, 3, 6, 7
STATS_FIELDS = ("inter_frame_processing_time", "transmit_output_time", "inter_frame_processing_margin",
                "inter_chirp_processing_margin", "active_frame_cpu_load", "inter_frame_cpu_load")
MAX_TLVS = 32
DEFAULT_MAX_RANGE = 100.0    # [m] without a configuration: beyond any IWR6843 profile's unambiguous range
DEFAULT_MAX_SPEED = 100.0    # [m/s] likewise for the unambiguous radial speed
SNR_LIMITS_DB = (0.0, 150.0)  # a detection is above its CFAR threshold, and below 16-bit ADC + FFT gains
TINY = 1e-20                  # a non-zero coordinate or speed below this is not a measurement but shifted bytes


def ti_to_radar_frame(xyz_ti: np.ndarray) -> np.ndarray:
    """float [..., 3] TI frame (x right, y forward, z up) -> radar frame (x forward, y left, z up) [m]."""
    xyz_ti = np.asarray(xyz_ti)
    return np.stack([xyz_ti[..., 1], -xyz_ti[..., 0], xyz_ti[..., 2]], axis=-1)


def radar_to_ti_frame(xyz: np.ndarray) -> np.ndarray:
    """float [..., 3] radar frame (x forward, y left, z up) -> TI frame (x right, y forward, z up) [m]."""
    xyz = np.asarray(xyz)
    return np.stack([-xyz[..., 1], xyz[..., 0], xyz[..., 2]], axis=-1)


FRAME_NAMES = {"radar": "the radar frame (x forward/boresight, y left, z up) [m]",
               "ti": "TI's frame (x right, y forward/boresight, z up) [m]"}
"""How ``hw parse-uart`` names the frame of reference of its points (``frames_to_cloud``)."""


@dataclass
class TlvFrame:
    """One packet of the data stream.

    Attributes:
        header: the 8 header fields (HEADER_FIELDS).
        offset: stream offset of its magic word [bytes]; ``nbytes``: bytes of the stream it spans.
        points: float32 [N, 4] x, y, z [m] in the radar frame (docs/ARCHITECTURE.md) and radial velocity [m/s].
        snr_db, noise_db: float32 [N] from the side-info TLV, or None.
        range_profile, noise_profile: uint16 [bins] (log2 magnitude, Q9), or None.
        stats: dict of STATS_FIELDS, or None.
        unknown_tlvs: types of TLVs skipped.
        damaged: True if any part of the packet was lost or corrupt; ``problems`` says what.
        dropped_points: points dropped as implausible (module docstring, "Plausibility").
        t_host: host time [s] when its last byte arrived (recordings with a timestamp index), or None.
    """

    header: dict
    offset: int
    nbytes: int = 0
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    snr_db: np.ndarray | None = None
    noise_db: np.ndarray | None = None
    range_profile: np.ndarray | None = None
    noise_profile: np.ndarray | None = None
    stats: dict | None = None
    unknown_tlvs: list[int] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    t_host: float | None = None
    dropped_points: int = 0

    @property
    def frame_number(self) -> int:
        return self.header["frame_number"]

    @property
    def damaged(self) -> bool:
        return bool(self.problems)

    def to_json(self) -> dict:
        d = {"frame_number": self.frame_number, "offset": self.offset, "damaged": self.damaged,
             "points": np.round(self.points.astype(np.float64), 6).tolist(), "header": self.header}
        if self.t_host is not None:
            d["t_host"] = self.t_host
        for name in ("snr_db", "noise_db", "range_profile", "noise_profile"):
            v = getattr(self, name)
            if v is not None:
                d[name] = np.round(v.astype(np.float64), 3).tolist()
        if self.stats is not None:
            d["stats"] = self.stats
        if self.unknown_tlvs:
            d["unknown_tlvs"] = self.unknown_tlvs
        if self.problems:
            d["problems"] = self.problems
        if self.dropped_points:
            d["dropped_points"] = self.dropped_points
        return d


def _drop_implausible(frame: TlvFrame, max_range: float, max_speed: float) -> None:
    """Remove points (and their side info) beyond the unambiguous range or speed, or with absurd SNR."""
    p = frame.points.astype(np.float64)
    if not len(p):
        return
    with np.errstate(over="ignore", invalid="ignore"):
        r = np.sqrt(np.sum(p[:, :3] ** 2, axis=1))
    bad_r = ~(r <= max_range)
    bad_v = ~(np.abs(p[:, 3]) <= max_speed)
    side = frame.snr_db is not None and len(frame.snr_db) == len(p)
    bad_s = ~((frame.snr_db >= SNR_LIMITS_DB[0]) & (frame.snr_db <= SNR_LIMITS_DB[1])) if side else np.zeros(len(p), bool)
    a = np.abs(p)
    bad_t = np.any((a > 0) & (a < TINY), axis=1)
    bad = bad_r | bad_v | bad_s | bad_t
    if not bad.any():
        return
    why = [f"{n} beyond {what}" for n, what in ((int(bad_r.sum()), f"the unambiguous range {max_range:.4g} m"),
                                               (int(bad_v.sum()), f"the unambiguous speed {max_speed:.4g} m/s"),
                                               (int(bad_s.sum()), f"SNR {SNR_LIMITS_DB[0]:g}..{SNR_LIMITS_DB[1]:g} dB"))
           if n]
    if bad_t.any():
        why.append(f"{int(bad_t.sum())} with values below {TINY:g} (shifted float bytes)")
    n = int(bad.sum())
    frame.problems.append(f"{n} of {len(p)} point{'s' if len(p) != 1 else ''} implausible, dropped "
                          f"({', '.join(why)})")
    frame.dropped_points = n
    frame.points = frame.points[~bad]
    if side:
        frame.snr_db, frame.noise_db = frame.snr_db[~bad], frame.noise_db[~bad]


def _header_problem(h: dict, max_packet_len: int) -> str | None:
    n = h["total_packet_len"]
    if not HEADER.size <= n <= max_packet_len:
        return f"totalPacketLen {n} outside [{HEADER.size}, {max_packet_len}]"
    if h["num_tlvs"] > MAX_TLVS:
        return f"numTLVs {h['num_tlvs']} > {MAX_TLVS}"
    if 16 * h["num_detected_obj"] > n - HEADER.size:
        return f"numDetectedObj {h['num_detected_obj']} does not fit in {n} bytes"
    return None


def _decode_tlvs(frame: TlvFrame, body: bytes) -> None:
    """Decode the TLVs of ``body`` (the packet after its header) into ``frame``; stop at the first damage."""
    h = frame.header
    n_obj = h["num_detected_obj"]
    pos = 0
    for k in range(h["num_tlvs"]):
        if pos + TLV_HEADER.size > len(body):
            frame.problems.append(f"TLV {k + 1}/{h['num_tlvs']} missing ({len(body) - pos} bytes left)")
            return
        kind, length = TLV_HEADER.unpack_from(body, pos)
        value = body[pos + TLV_HEADER.size: pos + TLV_HEADER.size + length]
        if length > len(body) - pos - TLV_HEADER.size:
            frame.problems.append(f"TLV {k + 1} (type {kind}, length {length}) overruns the packet "
                                  f"({len(body) - pos - TLV_HEADER.size} bytes left)")
            return
        expected = {TLV_POINTS: 16 * n_obj, TLV_SIDE_INFO: 4 * n_obj, TLV_STATS: 24}.get(kind)
        if expected is not None and length != expected:
            frame.problems.append(f"TLV {k + 1} (type {kind}) has length {length}, expected {expected}")
            return
        if kind == TLV_POINTS:
            p = np.frombuffer(value, "<f4").reshape(-1, 4)
            if not np.all(np.isfinite(p)):
                frame.problems.append(f"TLV {k + 1} (points) has non-finite values")
                return
            frame.points = np.concatenate([ti_to_radar_frame(p[:, :3]), p[:, 3:]], axis=1).astype(np.float32)
        elif kind == TLV_SIDE_INFO:
            s = np.frombuffer(value, "<i2").reshape(-1, 2).astype(np.float32) * 0.1
            frame.snr_db, frame.noise_db = s[:, 0], s[:, 1]
        elif kind in (TLV_RANGE_PROFILE, TLV_NOISE_PROFILE):
            if length % 2:
                frame.problems.append(f"TLV {k + 1} (type {kind}) has odd length {length}")
                return
            prof = np.frombuffer(value, "<u2").copy()
            if kind == TLV_RANGE_PROFILE:
                frame.range_profile = prof
            else:
                frame.noise_profile = prof
        elif kind == TLV_STATS:
            frame.stats = dict(zip(STATS_FIELDS, struct.unpack("<6I", value)))
        else:
            frame.unknown_tlvs.append(int(kind))
        pos += TLV_HEADER.size + length


class TlvParser:
    """Incremental parser: ``feed(bytes)`` returns the packets completed so far; ``close()`` the rest.

    Counters: ``frames`` (packets reported), ``damaged`` (of those, damaged ones), ``points``,
    ``skipped_bytes`` (bytes outside any packet: noise before a magic word, rejected headers),
    ``dropped_points`` (implausible points removed; module docstring). ``radar``: a RadarConfig whose
    ``max_range`` and ``max_velocity`` bound the points (default: DEFAULT_MAX_RANGE, DEFAULT_MAX_SPEED).
    """

    def __init__(self, max_packet_len: int = 1 << 20, radar=None):
        self.max_packet_len = max_packet_len
        self.max_range = DEFAULT_MAX_RANGE if radar is None else float(radar.max_range)
        self.max_speed = DEFAULT_MAX_SPEED if radar is None else float(radar.max_velocity)
        self._buf = bytearray()
        self._base = 0  # stream offset of _buf[0]
        self.frames = self.damaged = self.points = self.skipped_bytes = self.dropped_points = 0

    def _skip(self, n: int):
        del self._buf[:n]
        self._base += n
        self.skipped_bytes += n

    def _emit(self, n: int, truncated_by: str | None) -> TlvFrame:
        buf = bytes(self._buf[:n])
        fields = HEADER.unpack_from(buf)[1:]
        frame = TlvFrame(dict(zip(HEADER_FIELDS, fields)), self._base, n)
        if truncated_by:
            frame.problems.append(f"packet of {frame.header['total_packet_len']} bytes cut after {n} by {truncated_by}")
        _decode_tlvs(frame, buf[HEADER.size:])
        _drop_implausible(frame, self.max_range, self.max_speed)
        self.dropped_points += frame.dropped_points
        del self._buf[:n]
        self._base += n
        self.frames += 1
        self.damaged += frame.damaged
        self.points += len(frame.points)
        return frame

    def _magic_may_start(self, n: int) -> bool:
        """Could a magic word start in the last 7 bytes before ``n`` and run on past the buffer's end?"""
        return any(MAGIC.startswith(self._buf[s:]) for s in range(max(len(MAGIC), len(self._buf) - len(MAGIC) + 1), n))

    def feed(self, data: bytes, final: bool = False) -> list[TlvFrame]:
        self._buf += data
        out = []
        while True:
            i = self._buf.find(MAGIC)
            if i < 0:
                # keep a tail that may be the start of a magic word split across reads
                keep = 0 if final else len(MAGIC) - 1
                if len(self._buf) > keep:
                    self._skip(len(self._buf) - keep)
                return out
            if i:
                self._skip(i)
            if len(self._buf) < HEADER.size:
                if final:
                    self._skip(len(self._buf))  # a magic word without a whole header: nothing to report
                return out
            header = dict(zip(HEADER_FIELDS, HEADER.unpack_from(self._buf)[1:]))
            if _header_problem(header, self.max_packet_len):
                self._skip(1)  # a corrupt header or a magic-like byte pattern: look for the next magic
                continue
            n = header["total_packet_len"]
            # a magic word that starts inside the declared length (even one running past its end) means
            # bytes were lost and the next packet has begun
            j = self._buf.find(MAGIC, len(MAGIC), min(len(self._buf), n + len(MAGIC) - 1))
            if 0 <= j < HEADER.size:
                self._skip(j)  # a magic word inside this header: the header is not real
            elif 0 <= j < n:
                out.append(self._emit(j, "the next magic word"))
            elif len(self._buf) >= n:
                if not final and len(self._buf) < n + len(MAGIC) - 1 and self._magic_may_start(n):
                    return out  # the packet's last bytes may begin a magic word: wait for the next read
                out.append(self._emit(n, None))
            elif final:
                out.append(self._emit(len(self._buf), "the end of the stream"))
            else:
                return out

    def close(self) -> list[TlvFrame]:
        """End of stream: report a last, truncated packet if there is one."""
        return self.feed(b"", final=True)

    def summary(self) -> dict:
        return {"frames": self.frames, "points": self.points, "damaged": self.damaged,
                "skipped_bytes": self.skipped_bytes, "dropped_points": self.dropped_points}


def parse_stream(data: bytes, chunk: int | None = None, radar=None) -> tuple[list[TlvFrame], dict]:
    """Parse a whole byte stream (optionally fed in ``chunk``-byte pieces): (frames, summary)."""
    p = TlvParser(radar=radar)
    frames = []
    step = chunk or max(1, len(data))
    for a in range(0, len(data), step):
        frames += p.feed(data[a:a + step])
    frames += p.close()
    return frames, p.summary()


def encode_packet(frame_number: int, points_ti=None, range_profile=None, stats=None, side_info=None,
                  extra_tlvs=(), version: int = 0x03060200, platform: int = 0xA6843, pad_to: int = 32) -> bytes:
    """Build one packet as the demo sends it (tests, the fake board). ``points_ti``: float [N, 4] in TI's
    frame (x right, y forward, z up [m], doppler [m/s]); ``side_info``: int16 [N, 2] (snr, noise in 0.1 dB);
    ``extra_tlvs``: (type, bytes) pairs."""
    pts = np.zeros((0, 4), "<f4") if points_ti is None else np.asarray(points_ti, "<f4").reshape(-1, 4)
    tlvs = [(TLV_POINTS, pts.tobytes())]
    if range_profile is not None:
        tlvs.append((TLV_RANGE_PROFILE, np.asarray(range_profile, "<u2").tobytes()))
    if stats is not None:
        tlvs.append((TLV_STATS, struct.pack("<6I", *stats)))
    if side_info is not None:
        tlvs.append((TLV_SIDE_INFO, np.asarray(side_info, "<i2").reshape(-1, 2).tobytes()))
    tlvs += list(extra_tlvs)
    body = b"".join(TLV_HEADER.pack(t, len(v)) + v for t, v in tlvs)
    total = HEADER.size + len(body)
    total += -total % pad_to
    head = HEADER.pack(MAGIC, version, total, platform, frame_number, 0, len(pts), len(tlvs), 0)
    return (head + body).ljust(total, b"\0")


def read_debug_container(path, notes: list | None = None) -> tuple[dict, list[tuple[dict, bytes]]]:
    """Read the juhasch/xwr68xxisk debug recording: (metadata, [(header dict, payload bytes), ...]).

    Format: a Python dict literal line, then records ``FRAME_START\\nHEADER: {dict}\\nPAYLOAD_LEN: N\\n``
    + N bytes + ``\\nFRAME_END\\n``; the payload is the packet after its 40-byte header.

    A file whose first line is not a dict literal is not a container: ValueError naming the file. A
    record that is malformed (a header that is not a dict of the 8 HEADER_FIELDS as integers in
    [0, 2^32), a bad PAYLOAD_LEN, a missing FRAME_END) is dropped and the reader resyncs at the next
    ``FRAME_START``; a record cut short by the end of the file is dropped. Every complete record is
    kept, and one line per problem (naming the record and the byte offset) goes to ``notes``.
    """
    path = Path(path)
    b = path.read_bytes()
    notes = [] if notes is None else notes
    nl = b.find(b"\n")
    try:
        meta = ast.literal_eval(b[:nl if nl >= 0 else len(b)].decode())
    except (ValueError, SyntaxError, UnicodeDecodeError, MemoryError, RecursionError) as e:
        raise ValueError(f"{path}: not a debug container (its first line is not a dict literal: "
                         f"{type(e).__name__})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: not a debug container (its first line is a {type(meta).__name__}, not a dict)")
    start = b"FRAME_START\n"
    records, pos, k = [], nl + 1 if nl >= 0 else len(b), 0
    while pos < len(b):
        k += 1
        if not b.startswith(start, pos):
            nxt = b.find(start, pos)
            notes.append(f"{path}: {'skipped ' + str((nxt if nxt >= 0 else len(b)) - pos) + ' bytes'} at byte "
                         f"{pos} that are no record")
            if nxt < 0:
                break
            pos = nxt
        try:
            header, payload, end = _container_record(b, pos + len(start))
        except _CutShort as e:
            notes.append(f"{path}: record {k} at byte {pos} is cut short by the end of the file ({e}): dropped")
            break
        except ValueError as e:
            nxt = b.find(start, pos + 1)
            notes.append(f"{path}: record {k} at byte {pos} dropped: {e}")
            if nxt < 0:
                break
            pos = nxt
            continue
        records.append((header, payload))
        pos = end
    return meta, records


class _CutShort(ValueError):
    pass


def _container_record(b: bytes, pos: int) -> tuple[dict, bytes, int]:
    """One record's (header, payload, end offset) from just after its FRAME_START; ValueError if malformed."""
    e = b.find(b"\n", pos)
    if e < 0:
        raise _CutShort("in its HEADER line")
    line = b[pos:e]
    if not line.startswith(b"HEADER: "):
        raise ValueError("no HEADER line")
    try:
        header = ast.literal_eval(line[len(b"HEADER: "):].decode())
    except (ValueError, SyntaxError, UnicodeDecodeError, MemoryError, RecursionError, TypeError):
        raise ValueError("its HEADER is not a dict literal") from None
    if not isinstance(header, dict):
        raise ValueError(f"its HEADER is a {type(header).__name__}, not a dict")
    for f in HEADER_FIELDS:
        if f not in header:
            raise ValueError(f"its HEADER lacks {f!r}")
        v = header[f]
        if type(v) is not int or not 0 <= v < 1 << 32:
            raise ValueError(f"its HEADER's {f} is {v!r:.40}, not an integer in [0, 2^32)")
    header = {f: header[f] for f in HEADER_FIELDS}
    pos = e + 1
    e = b.find(b"\n", pos)
    if e < 0:
        raise _CutShort("in its PAYLOAD_LEN line")
    line = b[pos:e]
    if not line.startswith(b"PAYLOAD_LEN: ") or not line[len(b"PAYLOAD_LEN: "):].strip().isdigit():
        raise ValueError(f"bad PAYLOAD_LEN line {line[:40]!r}")
    n = int(line[len(b"PAYLOAD_LEN: "):])
    payload = b[e + 1: e + 1 + n]
    end = e + 1 + n
    if len(payload) != n:
        raise _CutShort(f"{len(payload)} of {n} payload bytes")
    tail = b"\nFRAME_END\n"
    if not b.startswith(tail, end):
        if tail.startswith(b[end:]):
            raise _CutShort("before its FRAME_END")
        raise ValueError(f"no FRAME_END after its {n} payload bytes")
    return header, payload, end + len(tail)


def container_to_stream(records) -> bytes:
    """The byte stream the board sent, rebuilt from container records (magic + header + payload each)."""
    return b"".join(HEADER.pack(MAGIC, *(h[f] for f in HEADER_FIELDS)) + p for h, p in records)


def is_debug_container(head: bytes) -> bool:
    return head.startswith(b"{'") or head.startswith(b'{"')


def times_path(dump) -> Path:
    """The timestamp index written beside a raw dump by ``hw record``: ``DUMP.times.csv``."""
    return Path(str(dump) + ".times.csv")


def load_dump(path, notes: list | None = None) -> tuple[bytes, np.ndarray | None]:
    """A UART dump as the byte stream the board sent, and its timestamp index if there is one.

    ``path`` is a raw dump (as ``hw record`` writes) or a debug container (``read_debug_container``). The
    index is float64 [reads, 2]: stream offset after each read [bytes], host time of that read [s].
    ``notes`` collects one line per damaged container record that was dropped.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder, expected a UART dump file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such UART dump")
    with open(path, "rb") as f:
        head = f.read(2)
    if is_debug_container(head):
        return container_to_stream(read_debug_container(path, notes)[1]), None
    index = None
    tp = times_path(path)
    if tp.is_file():
        try:
            index = np.loadtxt(tp, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
        except ValueError as e:
            raise ValueError(f"{tp}: bad timestamp index ({e})") from None
        if index.shape[1:] != (2,) or np.any(np.diff(index[:, 0]) < 0):
            raise ValueError(f"{tp}: expected rows 'end_offset,t' with non-decreasing offsets")
    return path.read_bytes(), index


def describe_bytes(data: bytes) -> str:
    """A few words on what a byte string that holds no UART frame looks like (for error messages)."""
    n = len(data)
    if n == 0:
        return "it is empty"
    magic = data.count(MAGIC)
    if magic:
        return (f"it holds {magic} magic word{'s' if magic > 1 else ''} but no valid packet header after "
                f"{'any' if magic > 1 else 'it'}")
    a = np.frombuffer(data, np.uint8)
    if not a.any():
        return "it is all zero bytes"
    try:
        text = data[:4096].decode("utf-8")
        if sum(c.isprintable() or c in "\r\n\t" for c in text) > 0.95 * len(text):
            return f"it is text (starts {text[:30]!r})"
    except UnicodeDecodeError:
        pass
    counts = np.bincount(a, minlength=256) / n
    entropy = float(-(counts[counts > 0] * np.log2(counts[counts > 0])).sum())
    if n >= 64 and n % 4 == 0:
        hi = a[1::2]   # int16 little-endian: small samples have high bytes near 0x00 or 0xFF
        near = np.mean((hi <= 0x0F) | (hi >= 0xF0))
        if near > 0.8:
            return (f"it looks like 16-bit samples ({near:.0%} of the high bytes of little-endian int16 "
                    "are small), e.g. a DCA1000 adc_data.bin: import that with `millipcd hw import --adc`")
    if entropy > 7.5:
        return f"it looks like random or compressed data ({entropy:.2f} bits of entropy per byte)"
    return f"no structure recognised ({entropy:.2f} bits of entropy per byte)"


def stamp_frames(frames: list[TlvFrame], index: np.ndarray | None) -> None:
    """Set each frame's ``t_host`` to the time of the read that delivered its last byte."""
    if index is None or not len(index):
        return
    for f in frames:
        k = min(int(np.searchsorted(index[:, 0], f.offset + f.nbytes, side="left")), len(index) - 1)
        f.t_host = float(index[k, 1])


def frames_to_cloud(frames: list[TlvFrame], ti_frame: bool = False):
    """One ``PointCloud`` of every frame's points, and the name of their frame of reference (``FRAME_NAMES``).

    xyz float32 [N, 3] in the radar frame (or TI's with ``ti_frame``) [m]; attributes ``velocity`` float32 [N]
    (radial [m/s]), ``frame`` int32 [N] (the packet's frame number), ``snr_db`` and ``noise_db`` float32 [N]
    (NaN where a frame had no side info) and, for recordings with timestamps, ``t_host`` float64 [N] [s].
    """
    from millipcd.pointcloud import PointCloud

    pts = [f.points for f in frames]
    xyz = np.concatenate([p[:, :3] for p in pts]) if pts else np.zeros((0, 3), np.float32)
    attrs = {"velocity": np.concatenate([p[:, 3] for p in pts]).astype(np.float32) if pts else np.zeros(0, np.float32),
             "frame": np.concatenate([np.full(len(f.points), f.frame_number, np.int32) for f in frames] or
                                     [np.zeros(0, np.int32)])}
    for name in ("snr_db", "noise_db"):
        attrs[name] = np.concatenate([np.full(len(f.points), np.nan, np.float32) if getattr(f, name) is None
                                      else getattr(f, name).astype(np.float32) for f in frames] or [np.zeros(0)])
    if frames and all(f.t_host is not None for f in frames):
        attrs["t_host"] = np.concatenate([np.full(len(f.points), f.t_host) for f in frames])
    xyz = radar_to_ti_frame(xyz) if ti_frame else xyz
    return PointCloud(xyz, attrs), FRAME_NAMES["ti" if ti_frame else "radar"]
