"""DCA1000EVM raw ADC files (``adc_data.bin``) -> complex64 [frame, loop, tx, rx, sample].

What a DCA1000 writes (mmWave Studio's post-processed ``adc_data.bin`` or the DCA1000 CLI's raw file with
packet headers removed) is a flat stream of int16 little-endian values, signed two's complement (never
uint16: reading it as uint16 turns every negative sample into ~65000). For an xWR68xx with 2 LVDS lanes
and complex output, each group of 4 int16 holds 2 samples, ``[I(n), I(n+1), Q(n), Q(n+1)]`` ("IIQQ").
Within a chirp come RX0's samples, then RX1's, ... (non-interleaved, the only mode xWR68xx has); chirps
follow in firing order, chirp ``c = loop * n_tx + tx``. Verified against the shared real capture
(``../shared/testdata/real_captures/iwr6843isk_dca1000_mmwave_eyes``).

Layouts (``AdcFormat.layout``):
    ``iiqq``  as above (mmWave Studio with iqSwapSel = 0).
    ``qqii``  I and Q swapped, ``[Q(n), Q(n+1), I(n), I(n+1)]``: what LVDS streaming from the out-of-box
              demo gives (its ADC buffer is configured with ``adcbufCfg ... SampleSwap=1``: I in the MSBs,
              Q in the LSBs, which the hardware accelerator needs; inferred from TI's ADCBUF documentation,
              not verified on a recording). Reading it as ``iiqq`` conjugates the data: targets appear at
              negative beat frequency (mirrored range bins), which ``millipcd hw import --layout`` fixes.
    ``iqiq``  ``[I(n), Q(n), I(n+1), Q(n+1)]``, the layout some tools assume; wrong for xWR68xx (it
              smears targets), kept so that data written by such tools can be read back.
    ``real``  real-only ADC output (``adcCfg 2 0``): one int16 per sample; stored as complex64 with zero
              imaginary part.

Misalignment: a byte lost or inserted (a broken copy, a bad tool) shifts every later int16 by one byte,
so every later frame is garbage although the file still opens. The sample stream shows it: ADC samples
are small against the int16 range, so the high byte of each little-endian int16 (odd offsets) stays
near 0x00/0xFF while the low byte is spread evenly; after a one-byte shift the roles swap.
``find_misalignment`` finds where (to within ``MISALIGN_BLOCK`` bytes); a file of odd size (every
single-byte loss or insertion makes one) is checked on opening and warns with the offset and frame.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from millipcd.radar import RadarConfig

LAYOUTS = ("iiqq", "qqii", "iqiq", "real")
MISALIGN_BLOCK = 512   # bytes per block of the misalignment scan


@dataclass(frozen=True)
class AdcFormat:
    """How ADC samples are laid out in a DCA1000 file.

    Attributes:
        layout: one of LAYOUTS (see the module docstring).
        rx_interleaved: True if samples of the RX channels alternate (sample n of RX0, RX1, ..., then n+1);
            False (default, and the only xWR68xx mode) if each RX's whole chirp follows the previous RX's.
    """

    layout: str = "iiqq"
    rx_interleaved: bool = False

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"unknown ADC layout {self.layout!r}; expected one of {', '.join(LAYOUTS)}")

    @property
    def values_per_sample(self) -> int:
        """int16 values per ADC sample (2 for complex, 1 for real)."""
        return 1 if self.layout == "real" else 2


def frame_values(radar: RadarConfig, fmt: AdcFormat) -> int:
    """Number of int16 values in one frame."""
    return radar.chirps_per_frame * radar.num_rx * radar.num_samples * fmt.values_per_sample


def decode_frames(raw: np.ndarray, radar: RadarConfig, fmt: AdcFormat) -> np.ndarray:
    """int16 [F, frame_values] -> complex64 [F, loop, tx, rx, sample] (one row of ``raw`` per frame)."""
    L, T, R, N = radar.frame_shape
    raw = np.asarray(raw)
    F = raw.shape[0]
    n_chirp = R * N  # samples per chirp, all RX
    if fmt.layout == "real":
        chirps = raw.reshape(F, L, T, n_chirp).astype(np.float32).astype(np.complex64)
    elif fmt.layout == "iqiq":
        g = raw.reshape(F, L, T, n_chirp, 2).astype(np.float32)
        chirps = (g[..., 0] + 1j * g[..., 1]).astype(np.complex64)
    else:
        if n_chirp % 2:
            raise ValueError(f"layout {fmt.layout} packs 2 samples per group; {R} RX x {N} samples is odd")
        g = raw.reshape(F, L, T, n_chirp // 2, 4).astype(np.float32)
        i_part, q_part = (g[..., 0:2], g[..., 2:4]) if fmt.layout == "iiqq" else (g[..., 2:4], g[..., 0:2])
        chirps = np.empty((F, L, T, n_chirp // 2, 2), dtype=np.complex64)
        chirps.real = i_part
        chirps.imag = q_part
        chirps = chirps.reshape(F, L, T, n_chirp)
    if fmt.rx_interleaved:
        return np.ascontiguousarray(chirps.reshape(F, L, T, N, R).swapaxes(-1, -2))
    return chirps.reshape(F, L, T, R, N)


class AdcRecording:
    """A DCA1000 ``.bin`` file opened memory-mapped: opening costs nothing, frames decode on access.

    ``rec[i]`` -> complex64 [loop, tx, rx, sample]; ``rec[a:b]`` -> complex64 [frame, loop, tx, rx, sample];
    ``rec.read()`` all frames. A trailing partial frame (a recording stopped mid-frame) is never decoded:
    ``dropped_bytes`` says how many bytes were left over, and opening warns once.

    Attributes:
        path, radar, format: the file, its RadarConfig and AdcFormat.
        num_frames: complete frames in the file.
        frame_bytes: bytes per frame.
        dropped_bytes: trailing bytes that do not make a whole frame (ignored).
        misaligned_at: byte offset where the sample stream slips by one byte (files of odd size), or None.
    """

    def __init__(self, path, radar: RadarConfig, fmt: AdcFormat | str = "iiqq", quiet: bool = False):
        self.path = Path(path)
        self.radar = radar
        self.format = AdcFormat(fmt) if isinstance(fmt, str) else fmt
        if self.path.is_dir():
            raise IsADirectoryError(f"{self.path}: is a directory, expected a DCA1000 adc_data.bin file")
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such ADC file")
        size = self.path.stat().st_size
        per_frame = frame_values(radar, self.format)
        self.frame_bytes = per_frame * 2
        self.num_frames = size // self.frame_bytes
        self.dropped_bytes = size - self.num_frames * self.frame_bytes
        if self.num_frames == 0:
            raise ValueError(f"{self.path}: {size} bytes is less than one frame ({self.frame_bytes} bytes for "
                             f"{radar.num_loops} loops x {radar.num_tx} TX x {radar.num_rx} RX x "
                             f"{radar.num_samples} samples, layout {self.format.layout}); wrong config?")
        self._raw = np.memmap(self.path, dtype="<i2", mode="r", shape=(self.num_frames, per_frame))
        self.misaligned_at = find_misalignment(self.path) if size % 2 else None
        if (self.dropped_bytes or self.misaligned_at is not None) and not quiet:
            warnings.warn(self.report(), stacklevel=2)

    def report(self) -> str:
        """One line: frames read and any partial frame dropped."""
        s = f"{self.path}: {self.num_frames} frame{'s' if self.num_frames != 1 else ''} of {self.frame_bytes} bytes"
        if self.misaligned_at is not None:
            at = self.misaligned_at
            k = max(0, at - MISALIGN_BLOCK) // self.frame_bytes   # the earliest frame the slip may be in
            s += (f"; the int16 sample stream slips by one byte near byte {at} (within 1 KiB, frame {k}): "
                  f"a byte was lost or inserted there, so frames from {k} on are garbage")
        if self.dropped_bytes:
            s += (f"; trailing partial frame of {self.dropped_bytes} bytes "
                  f"({self.dropped_bytes / self.frame_bytes:.1%} of a frame) dropped")
        return s

    def __len__(self) -> int:
        return self.num_frames

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.num_frames,) + self.radar.frame_shape

    def raw(self) -> np.ndarray:
        """The memory map: int16 [frame, frame_values], undecoded."""
        return self._raw

    def __getitem__(self, key):
        if isinstance(key, (int, np.integer)):
            i = int(key) + self.num_frames if key < 0 else int(key)
            if not 0 <= i < self.num_frames:
                raise IndexError(f"frame {key} out of range for {self.num_frames} frames")
            return decode_frames(self._raw[i:i + 1], self.radar, self.format)[0]
        if isinstance(key, slice):
            return decode_frames(self._raw[key], self.radar, self.format)
        raise TypeError(f"frame index must be an int or a slice, got {type(key).__name__}")

    def read(self) -> np.ndarray:
        """All frames: complex64 [frame, loop, tx, rx, sample] (loads the file into memory)."""
        return self[:]

    def iter_frames(self):
        """Yield complex64 [loop, tx, rx, sample] frame by frame (constant memory)."""
        for i in range(self.num_frames):
            yield self[i]


def _parity_scores(b: np.ndarray) -> np.ndarray:
    """Per MISALIGN_BLOCK block of bytes uint8 [n]: mean |int8| of even-offset minus odd-offset bytes.
    Aligned little-endian int16 samples give a large positive score (the odd, high bytes are small)."""
    n = len(b) // MISALIGN_BLOCK * MISALIGN_BLOCK
    blocks = b[:n].view(np.int8).reshape(-1, MISALIGN_BLOCK // 2, 2).astype(np.int16)
    mag = np.abs(blocks).mean(axis=1)                      # [blocks, 2]: even, odd offsets
    return mag[:, 0] - mag[:, 1]


def find_misalignment(data, start: int = 0, margin: float = 16.0) -> int | None:
    """Byte offset where the int16 stream ``data`` (a path or bytes) slips by one byte, or None if it
    stays aligned: the end of the last block that still looked aligned (a block of 512 bytes looks
    aligned while most of it is), so the slip lies within a block before and two blocks after it. Blocks that tell nothing (zeros, full-scale noise) are skipped;
    a slip is reported where two blocks in a row disagree with the alignment seen before them."""
    b = np.memmap(data, dtype=np.uint8, mode="r") if isinstance(data, (str, Path)) else np.frombuffer(data, np.uint8)
    chunk = MISALIGN_BLOCK * 8192
    state = None          # +1: aligned (high bytes at odd offsets), -1: shifted by one byte
    ok_end, run = 0, 0    # end of the last block that agreed with ``state``; disagreeing blocks since
    for a in range(start - start % MISALIGN_BLOCK, len(b), chunk):
        score = _parity_scores(np.asarray(b[a:a + chunk]))
        for k in np.flatnonzero(np.abs(score) > margin):
            sign, at = (1 if score[k] > 0 else -1), a + int(k) * MISALIGN_BLOCK
            if state is None:
                state = sign
                if sign < 0:
                    return 0       # shifted from the first telling block on (a stray byte at the start)
                ok_end = at + MISALIGN_BLOCK
            elif sign != state:
                run += 1
                if run >= 2:
                    return ok_end  # the slip lies between here and the first disagreeing block
            else:
                ok_end, run = at + MISALIGN_BLOCK, 0
    return None


def read_adc(path, radar: RadarConfig, fmt: AdcFormat | str = "iiqq") -> AdcRecording:
    """Open a DCA1000 ``.bin`` (memory-mapped). See AdcRecording."""
    return AdcRecording(path, radar, fmt)


def encode_frames(adc: np.ndarray, fmt: AdcFormat | str = "iiqq") -> bytes:
    """Inverse of decode_frames: complex [F, loop, tx, rx, sample] (integer-valued) -> the file's bytes.

    Used to write synthetic recordings for tests and by the UDP sender that replays a capture.
    """
    fmt = AdcFormat(fmt) if isinstance(fmt, str) else fmt
    adc = np.asarray(adc)
    F, L, T, R, N = adc.shape
    chirps = adc.swapaxes(-1, -2) if fmt.rx_interleaved else adc
    chirps = chirps.reshape(F, L, T, R * N)
    i_part = np.rint(chirps.real).astype("<i2")
    q_part = np.rint(chirps.imag).astype("<i2")
    if fmt.layout == "real":
        out = i_part
    elif fmt.layout == "iqiq":
        out = np.stack([i_part, q_part], axis=-1)
    else:
        i2 = i_part.reshape(F, L, T, -1, 2)
        q2 = q_part.reshape(F, L, T, -1, 2)
        out = np.concatenate([i2, q2] if fmt.layout == "iiqq" else [q2, i2], axis=-1)
    return np.ascontiguousarray(out).tobytes()
