"""The Capture: one radar scan in one HDF5 file, the contract between sim/, hardware/ and millipcd/.

Format version 1 (``*.capture.h5``)::

    /adc                  complex64 [frame, loop, tx, rx, sample]  IF samples, TI sign convention
                                                                   (targets at positive beat frequency)
    /t                    float64   [frame]                         frame start time [s], strictly increasing
    /world_T_radar        float64   [frame, 4, 4]                   radar pose in the world frame (rigid) [m]
    /ground_truth/points  float32   [M, 3]                          optional dense surface points, world [m]
    /sim/<name>           any       [frame, ...]                    optional per-frame simulator statistics;
                                                                   attr ``columns`` names the last axis
                                                                   (sim/path_counts, sim/path_power)
    attrs: format_version = 1, source ("sim" | "iwr6843" | ...), radar (RadarConfig JSON),
           provenance (JSON: generator, seed, versions, input files), num_frames (frames committed)

The writer appends one frame at a time and flushes after each, in HDF5's single-writer/multiple-reader
(SWMR) mode, so a writer that is killed leaves a file that reads up to its last complete frame
(``num_frames`` is the commit marker; a frame being written when the writer died is ignored). Only
numpy and h5py are imported here, so hardware/ stays light.
"""

from __future__ import annotations

import io
import json
import os
import re
import warnings
from pathlib import Path

import h5py
import numpy as np

from millipcd.radar import RadarConfig

FORMAT_VERSION = 1
FRAME_DATASETS = ("adc", "t", "world_T_radar")
# the order of sim/path_counts and sim/path_power in captures written before they carried a ``columns``
# attribute (where "refraction" was always 0 at the default depth and scatter behind walls was not counted)
LEGACY_PATH_COLUMNS = ("specular", "diffuse", "refraction", "total")


class CaptureError(ValueError):
    """A capture file is malformed or disagrees with its radar configuration; the message names the file."""


def check_pose(T, what: str = "pose", tol: float = 1e-5) -> np.ndarray:
    """Return ``T`` as float64 [..., 4, 4] or raise ValueError if it is not finite and rigid."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape[-2:] != (4, 4):
        raise ValueError(f"{what} must be 4x4 matrices, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        bad = np.argwhere(~np.isfinite(T).all(axis=(-1, -2))).ravel()
        raise ValueError(f"{what} has non-finite entries" + (f" (first at frame {bad[0]})" if bad.size else ""))
    R = T[..., :3, :3]
    err_orth = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-1, -2))
    err_row = np.abs(T[..., 3, :] - [0, 0, 0, 1]).max(axis=-1)
    det = np.linalg.det(R)
    bad = (err_orth > tol) | (err_row > tol) | (det < 0)
    if np.any(bad):
        i = np.argwhere(np.atleast_1d(bad)).ravel()[0]
        raise ValueError(f"{what} is not rigid (first at frame {i}: |R^T R - I| = "
                         f"{np.atleast_1d(err_orth)[i]:.2e}, det = {np.atleast_1d(det)[i]:.3f})")
    return T


def _open_h5_read(path: Path) -> h5py.File:
    try:
        return h5py.File(path, "r")
    except OSError as e:
        if "already open for write" in str(e):
            # A writer in SWMR mode that was killed leaves the file flagged as open; SWMR-read still works.
            return h5py.File(path, "r", libver="latest", swmr=True)
        raise


PROVENANCE_ROOM = 8192      # bytes the provenance attribute holds at least (JSON padded with spaces)
PROVENANCE_MAX_FIXED = 60_000   # larger ones are variable-length strings (HDF5 keeps compact attributes < 64 KiB)


def _write_provenance(h: h5py.File, provenance: dict, create: bool = False) -> None:
    """The provenance attribute: JSON in a fixed-size string with room to grow, so that the writer's last
    update (run figures) is written in place. A rewritten attribute of another size would move the root
    group's header to the end of the file, and a copy cut short would then lose the index of every frame."""
    text = json.dumps(provenance).encode()
    old = None if create else h.attrs.get_id("provenance") if "provenance" in h.attrs else None
    size = old.dtype.itemsize if old is not None and old.dtype.kind == "S" else None
    if size is not None and len(text) <= size:
        h.attrs.modify("provenance", np.bytes_(text.ljust(size)))
        return
    room = max(PROVENANCE_ROOM, 2 * len(text))
    if "provenance" in h.attrs:
        del h.attrs["provenance"]
    if room <= PROVENANCE_MAX_FIXED:
        h.attrs.create("provenance", np.bytes_(text.ljust(room)), dtype=f"S{room}")
    else:
        h.attrs["provenance"] = text.decode()


class _ZeroPadded(io.RawIOBase):
    """A truncated file read as if it had its full ``size`` [bytes]: the missing tail reads as zeros, so
    HDF5 opens it and the frames whose bytes all lie before the cut can be read."""

    def __init__(self, f, size: int):
        self._f, self._size, self._pos = f, size, 0

    def readable(self):
        return True

    def seekable(self):
        return True

    def seek(self, offset, whence=io.SEEK_SET):
        base = {io.SEEK_SET: 0, io.SEEK_CUR: self._pos, io.SEEK_END: self._size}[whence]
        self._pos = base + offset
        return self._pos

    def tell(self):
        return self._pos

    def readinto(self, b):
        self._f.seek(self._pos)
        got = self._f.readinto(b) or 0
        want = min(len(b), max(0, self._size - self._pos))
        if got < want:
            b[got:want] = bytes(want - got)
        self._pos += want
        return want


def _complete_frames(h: h5py.File, real_size: int) -> int:
    """Frames whose chunks of every per-frame dataset lie wholly in the first ``real_size`` bytes."""
    names = list(FRAME_DATASETS) + [f"sim/{k}" for k in h.get("sim", {})]
    complete = None
    for name in names:
        ds = h[name]
        per_chunk = ds.chunks[0] if ds.chunks else len(ds)
        n = 0
        for i in range(ds.id.get_num_chunks()):
            info = ds.id.get_chunk_info(i)
            if info.byte_offset is None or info.byte_offset + info.size > real_size:
                break
            n = min(len(ds), (info.chunk_offset[0] // per_chunk + 1) * per_chunk)
        complete = n if complete is None else min(complete, n)
    return complete or 0


class FrameArray:
    """Lazy, read-only view of a per-frame dataset, clipped to the committed frames.

    ``cap.adc[i]`` reads one frame from disk; ``cap.adc[a:b]`` reads a range; ``np.asarray(cap.adc)`` all.
    """

    def __init__(self, dataset: h5py.Dataset, num_frames: int):
        self._ds = dataset
        self.shape = (num_frames,) + tuple(dataset.shape[1:])
        self.dtype = dataset.dtype

    def __len__(self):
        return self.shape[0]

    def __getitem__(self, key):
        key = key if isinstance(key, tuple) else (key,)
        first, rest = key[0], key[1:]
        n = self.shape[0]
        if isinstance(first, (int, np.integer)):
            i = int(first) + n if first < 0 else int(first)
            if not 0 <= i < n:
                raise IndexError(f"frame {first} out of range for {n} frames")
            return self._ds[(i,) + rest]
        if isinstance(first, slice):
            start, stop, step = first.indices(n)
            if step != 1:
                return self._ds[(slice(start, stop),) + rest][::step]
            return self._ds[(slice(start, stop),) + rest]
        idx = np.asarray(first)
        if idx.dtype == bool or (idx.size and (idx.max() >= n or idx.min() < -n)):
            raise IndexError("FrameArray takes integers, slices or in-range integer arrays")
        return np.stack([self._ds[(int(i) % n,) + rest] for i in idx.ravel()]).reshape(idx.shape + self.shape[1:])

    def __array__(self, dtype=None, copy=None):
        a = self[:]
        return a.astype(dtype) if dtype is not None else a


class Capture:
    """A radar scan read from a ``*.capture.h5`` file (see the module docstring for the schema).

    Attributes:
        path: the file.
        radar: RadarConfig the ADC data was recorded with.
        num_frames: committed frames.
        adc: lazy FrameArray, complex64 [frame, loop, tx, rx, sample].
        t: float64 [frame] frame start times [s].
        world_T_radar: float64 [frame, 4, 4] radar poses in the world frame [m].
        ground_truth: float32 [M, 3] world-frame surface points [m], or None.
        source, provenance, format_version: file attributes.
    """

    def __init__(self, path, validate: bool = True, truncated_ok: bool = False):
        self.path = Path(path)
        self.truncated = False   # True: a file cut short, read up to its last complete frame (truncated_ok)
        self._raw = None
        if self.path.is_dir():
            raise CaptureError(f"{self.path}: is a directory, expected a .capture.h5 file")
        if not self.path.exists():
            raise CaptureError(f"{self.path}: no such file")
        complete = None
        try:
            self._h5 = _open_h5_read(self.path)
        except OSError as e:
            cut = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", str(e))
            if cut is None:
                raise CaptureError(f"{self.path}: not a readable HDF5 capture ({str(e).splitlines()[0]})") from None
            complete = self._open_truncated(int(cut.group(1)), int(cut.group(2)), truncated_ok)
        try:
            self._load(validate, complete)
        except CaptureError:
            self.close()
            raise
        except (KeyError, ValueError, TypeError) as e:
            self.close()
            raise CaptureError(f"{self.path}: {e}") from None

    def _open_truncated(self, size: int, stored: int, truncated_ok: bool) -> int:
        """Open a file cut short at ``size`` of its ``stored`` bytes; returns its complete frames. Without
        ``truncated_ok`` a CaptureError says how many it holds and how to go on."""
        what = f"truncated ({size:,} of its {stored:,} bytes)"
        self._raw = open(self.path, "rb")  # noqa: SIM115 (open while the Capture is: HDF5 reads through it)
        try:
            self._h5 = h5py.File(_ZeroPadded(self._raw, stored), "r")
            committed = int(self._h5.attrs["num_frames"])
            complete = min(committed, _complete_frames(self._h5, size))
            source = str(self._h5.attrs.get("source", ""))
        except (OSError, KeyError, ValueError, TypeError):
            self.close()
            raise CaptureError(f"{self.path}: {what}, and the HDF5 index it needs lies past the cut: no frame "
                               "can be read (copy it again, or simulate it again with --overwrite)") from None
        if not truncated_ok:
            self.close()
            go_on = ("`millipcd simulate` with the same ROOM_DIR and -o resumes it from there"
                     if source == "sim" else "Capture.open(path, truncated_ok=True) reads them")
            raise CaptureError(f"{self.path}: {what}: it holds {complete} complete frames of {committed}; {go_on}")
        self.truncated = True
        return complete

    @classmethod
    def open(cls, path, validate: bool = True, truncated_ok: bool = False) -> "Capture":
        return cls(path, validate=validate, truncated_ok=truncated_ok)

    def _fail(self, msg):
        raise CaptureError(f"{self.path}: {msg}")

    def _load(self, validate: bool, complete: int | None = None):
        h = self._h5
        version = h.attrs.get("format_version")
        if version is None:
            self._fail("not a capture (no format_version attribute)")
        if int(version) != FORMAT_VERSION:
            self._fail(f"format_version {int(version)} is not supported (this reader reads {FORMAT_VERSION})")
        self.format_version = int(version)
        for name in FRAME_DATASETS:
            if name not in h:
                self._fail(f"missing dataset '{name}'")
        try:
            self.radar = RadarConfig.from_json(h.attrs["radar"])
        except KeyError:
            self._fail("missing 'radar' attribute")
        except (ValueError, TypeError) as e:
            self._fail(f"bad radar configuration: {e}")
        self.source = str(h.attrs.get("source", ""))
        self.provenance = json.loads(h.attrs.get("provenance", "{}"))
        lengths = [h[n].shape[0] for n in FRAME_DATASETS]
        committed = int(h.attrs.get("num_frames", min(lengths)))
        self.num_frames = max(0, min([committed] + lengths + ([] if complete is None else [complete])))
        adc = h["adc"]
        if adc.ndim != 5 or tuple(adc.shape[1:]) != self.radar.frame_shape:
            self._fail(f"adc has shape {adc.shape}, radar config expects [frame, {', '.join(map(str, self.radar.frame_shape))}]"
                       " (loop, tx, rx, sample)")
        if adc.dtype != np.complex64:
            self._fail(f"adc dtype is {adc.dtype}, expected complex64")
        self.adc = FrameArray(adc, self.num_frames)
        self.t = np.asarray(h["t"][: self.num_frames], dtype=np.float64)
        self.world_T_radar = np.asarray(h["world_T_radar"][: self.num_frames], dtype=np.float64)
        try:
            gt = h.get("ground_truth/points")
            self.ground_truth = None if gt is None else np.asarray(gt[...], dtype=np.float32)
        except (KeyError, OSError):
            if complete is None:
                raise
            self.ground_truth = None   # a truncated file whose ground truth lay past the cut
        if validate:
            self._validate()

    def _validate(self):
        t, T = self.t, self.world_T_radar
        if T.shape != (self.num_frames, 4, 4):
            self._fail(f"world_T_radar has shape {T.shape}, expected [{self.num_frames}, 4, 4]")
        if not np.all(np.isfinite(t)):
            self._fail(f"t has non-finite values (first at frame {int(np.argmin(np.isfinite(t)))})")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            self._fail(f"t is not strictly increasing (frame {i + 1}: {float(t[i + 1])!r} s after {float(t[i])!r} s)")
        try:
            check_pose(T, "world_T_radar")
        except ValueError as e:
            self._fail(str(e))
        gt = self.ground_truth
        if gt is not None:
            if gt.ndim != 2 or gt.shape[1] != 3:
                self._fail(f"ground_truth/points has shape {gt.shape}, expected [M, 3]")
            if gt.shape[0] == 0:
                self._fail("ground_truth/points is empty")
            if not np.all(np.isfinite(gt)):
                self._fail("ground_truth/points has non-finite values")

    # ---- access ---------------------------------------------------------------------------------
    def extras(self) -> dict[str, np.ndarray]:
        """Per-frame simulator statistics under ``sim/`` (name -> array [frame, ...])."""
        g = self._h5.get("sim")
        if g is None:
            return {}
        return {k: np.asarray(v[: self.num_frames]) for k, v in g.items() if isinstance(v, h5py.Dataset)}

    def extras_columns(self) -> dict[str, tuple[str, ...]]:
        """Column names of the ``sim/`` datasets that name them (HDF5 attribute ``columns``)."""
        g = self._h5.get("sim")
        if g is None:
            return {}
        return {k: tuple(str(c.decode() if isinstance(c, bytes) else c) for c in v.attrs["columns"])
                for k, v in g.items() if isinstance(v, h5py.Dataset) and "columns" in v.attrs}

    def path_stats(self, name: str = "path_counts", warn=None) -> dict[str, np.ndarray]:
        """One of the simulator's per-frame path tables (``path_counts`` or ``path_power``) by column name:
        {column: array [frame]}. Captures written before the columns were named (no ``columns`` attribute)
        are read in the order they were written then, ``LEGACY_PATH_COLUMNS``, and ``warn`` (default
        ``warnings.warn``) is told so. Raises KeyError if the capture has no such table."""
        ex = self.extras()
        if name not in ex:
            raise KeyError(f"{self.path}: no sim/{name} (not a simulated capture, or written without path statistics)")
        cols = self.extras_columns().get(name)
        if cols is None:
            cols = LEGACY_PATH_COLUMNS
            (warn or warnings.warn)(f"{self.path}: sim/{name} has no 'columns' attribute (written before they were "
                                    f"named); read in the old order {', '.join(cols)}")
        table = ex[name]
        if table.ndim != 2 or table.shape[1] != len(cols):
            raise ValueError(f"{self.path}: sim/{name} has shape {table.shape}, expected [frame, {len(cols)}] "
                             f"for columns {', '.join(cols)}")
        return {c: table[:, i] for i, c in enumerate(cols)}

    @property
    def duration(self) -> float:
        """Time from the first frame start to the end of the last frame [s]."""
        if self.num_frames == 0:
            return 0.0
        return float(self.t[-1] - self.t[0] + self.radar.frame_period)

    @property
    def path_length(self) -> float:
        """Length of the radar's trajectory [m]."""
        p = self.world_T_radar[:, :3, 3]
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0

    def summary(self) -> dict:
        r = self.radar
        return {
            "path": str(self.path), "format_version": self.format_version, "source": self.source,
            "frames": self.num_frames, "duration_s": round(self.duration, 6),
            "frame_rate_hz": round(self.num_frames / self.duration, 3) if self.duration else None,
            "path_length_m": round(self.path_length, 4),
            "ground_truth_points": None if self.ground_truth is None else int(self.ground_truth.shape[0]),
            "adc_shape": list(self.adc.shape),
            "radar": {
                "name": r.name, "start_frequency_ghz": r.start_frequency / 1e9, "slope_mhz_per_us": r.slope / 1e12,
                "sample_rate_msps": r.sample_rate / 1e6, "samples": r.num_samples, "loops": r.num_loops,
                "tx": r.num_tx, "rx": r.num_rx, "bandwidth_ghz": round(r.bandwidth / 1e9, 4),
                "range_resolution_m": round(r.range_resolution, 5), "max_range_m": round(r.max_range, 3),
                "frame_period_ms": r.frame_period * 1e3,
            },
            "sim_datasets": sorted(self._h5["sim"].keys()) if "sim" in self._h5 else [],
            "provenance": self.provenance,
        }

    def close(self):
        h = getattr(self, "_h5", None)
        if h is not None and h.id.valid:
            h.close()
        if getattr(self, "_raw", None) is not None:
            self._raw.close()
            self._raw = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return f"Capture({str(self.path)!r}, source={self.source!r}, frames={self.num_frames})"


class CaptureWriter:
    """Writes a capture frame by frame (``append``) or a block at a time (``append_frames``); each call is
    flushed to disk before it returns.

    ``resume=True`` continues an existing file (e.g. after a crash): its committed frames are kept and new
    frames are appended; the radar configuration must match. Ground truth may be set at any time; set
    after the first frame, it is written when the writer closes.

    >>> with CaptureWriter(path, radar=cfg, source="sim") as w:
    ...     w.append(adc, t, world_T_radar)   # adc complex64 [loop, tx, rx, sample]; t [s]; 4x4 [m]
    ...     w.set_ground_truth(points)        # float32 [M, 3], world frame
    """

    def __init__(self, path, radar: RadarConfig, source: str, provenance: dict | None = None,
                 overwrite: bool = False, resume: bool = False):
        self.path = Path(path)
        self.radar = radar
        self.source = source
        self.provenance = dict(provenance or {})
        self._pending_gt = None
        self._extras_names: tuple[str, ...] | None = None
        self._last_t = -np.inf
        self.num_frames = 0
        self._h5 = None
        if self.path.exists() and resume:
            self._resume()
        elif self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path}: exists (pass overwrite=True to replace it, or resume=True)")
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._h5 = self._create(self.path)

    def _create(self, path: Path) -> h5py.File:
        h = h5py.File(path, "w", libver="latest")
        h.attrs["format_version"] = FORMAT_VERSION
        h.attrs["source"] = self.source
        h.attrs["radar"] = self.radar.to_json()
        _write_provenance(h, self.provenance, create=True)
        h.attrs["num_frames"] = 0
        h.create_group("ground_truth")   # linked from the root now: points written at close leave its header be
        return h

    def _resume(self):
        old = Capture(self.path, truncated_ok=True)   # a file cut short resumes from its last complete frame
        if old.radar != self.radar:
            old.close()
            raise CaptureError(f"{self.path}: cannot resume, its radar configuration differs from the writer's")
        if old.source != self.source:
            old.close()
            raise CaptureError(f"{self.path}: cannot resume, source is {old.source!r}, writer's is {self.source!r}")
        self.provenance = {**old.provenance, **self.provenance}
        # A file whose SWMR writer died cannot be reopened for writing (HDF5 keeps it flagged as open), so
        # the committed frames are copied into a fresh file that replaces the old one.
        tmp = self.path.with_name(self.path.name + ".resume.tmp")
        self._h5 = self._create(tmp)
        extras = old.extras()
        columns = old.extras_columns()
        for i in range(old.num_frames):
            self.append(old.adc[i], old.t[i], old.world_T_radar[i],
                        extras={k: v[i] for k, v in extras.items()} or None, extras_columns=columns or None)
        if old.ground_truth is not None:
            self._pending_gt = old.ground_truth
        old.close()
        self._h5.close()
        os.replace(tmp, self.path)
        self._h5 = h5py.File(self.path, "a", libver="latest")
        if self.num_frames:
            self._h5.swmr_mode = True

    def _fail(self, msg):
        raise ValueError(f"{self.path}: {msg}")

    def _create_frame_datasets(self):
        L, T, R, N = self.radar.frame_shape
        h = self._h5
        h.create_dataset("adc", shape=(0, L, T, R, N), maxshape=(None, L, T, R, N), dtype=np.complex64,
                         chunks=(1, L, T, R, N))
        h.create_dataset("t", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(1024,))
        h.create_dataset("world_T_radar", shape=(0, 4, 4), maxshape=(None, 4, 4), dtype=np.float64,
                         chunks=(256, 4, 4))

    def append(self, adc, t: float, world_T_radar, extras: dict | None = None,
               extras_columns: dict | None = None):
        """Append one frame: adc complex [loop, tx, rx, sample], t [s], world_T_radar [4, 4] (rigid).

        ``extras`` are per-frame statistics stored under ``sim/<name>``; the first frame fixes their names.
        ``extras_columns`` {name: [column names]} names the last axis of an extra (HDF5 attribute
        ``columns`` of ``sim/<name>``, read back by ``Capture.extras_columns``); used at the first frame.
        """
        self.append_frames(np.asarray(adc)[None], [t], np.asarray(world_T_radar)[None],
                           {k: np.asarray(v)[None] for k, v in (extras or {}).items()} or None, extras_columns)

    def append_frames(self, adc, t, world_T_radar, extras: dict | None = None, extras_columns: dict | None = None):
        """Append F frames at once, committed together by one flush (a writer killed meanwhile leaves the file
        at its previous commit): adc complex [F, loop, tx, rx, sample], t [F] [s], world_T_radar [F, 4, 4],
        extras {name: [F, ...]} (as ``append``'s, with a leading frame axis)."""
        adc = np.asarray(adc)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        F = len(t)
        if adc.shape != (F,) + tuple(self.radar.frame_shape):
            self._fail(f"frame {self.num_frames}: adc shape {adc.shape[1:]} does not match the radar's "
                       f"{self.radar.frame_shape} (loop, tx, rx, sample)")
        poses = np.asarray(world_T_radar, dtype=np.float64)
        extras = {k: np.asarray(v) for k, v in (extras or {}).items()}
        last = self._last_t
        for j in range(F):
            i = self.num_frames + j
            if not np.all(np.isfinite(adc[j])):
                self._fail(f"frame {i}: adc has non-finite samples")
            if not np.isfinite(t[j]) or t[j] <= last:
                self._fail(f"frame {i}: t = {float(t[j])!r} s is not finite and after the previous frame "
                           f"({float(last)!r} s)")
            last = t[j]
            try:
                check_pose(poses[j], f"frame {i}: world_T_radar")
            except ValueError as e:
                self._fail(str(e))
        if F == 0:
            return
        h, i = self._h5, self.num_frames
        if i == 0 and "adc" not in h:
            self._create_frame_datasets()
            for k, v in extras.items():
                v = v[0]
                ds = h.create_dataset(f"sim/{k}", shape=(0,) + v.shape, maxshape=(None,) + v.shape, dtype=v.dtype,
                                      chunks=(max(1, 4096 // max(1, v.size)),) + v.shape)
                cols = (extras_columns or {}).get(k)
                if cols is not None:
                    if v.ndim != 1 or len(cols) != v.shape[0]:
                        self._fail(f"extras_columns[{k!r}] names {len(cols)} columns, sim/{k} has shape {v.shape}")
                    ds.attrs["columns"] = [str(c) for c in cols]
            self._extras_names = tuple(sorted(extras))
            if self._pending_gt is not None:
                self._write_gt(self._pending_gt)
                self._pending_gt = None
            h.swmr_mode = True  # from here on: no new datasets, every flush leaves a readable file
        elif self._extras_names is None:
            self._extras_names = tuple(sorted(h["sim"].keys())) if "sim" in h else ()
        if tuple(sorted(extras)) != self._extras_names:
            self._fail(f"frame {i}: extras {sorted(extras)} differ from the first frame's {list(self._extras_names)}")
        for name, value in (("adc", adc.astype(np.complex64)), ("t", t), ("world_T_radar", poses),
                            *((f"sim/{k}", v) for k, v in extras.items())):
            if len(value) != F:
                self._fail(f"frame {i}: {name} has {len(value)} frames, adc has {F}")
            ds = h[name]
            ds.resize(i + F, axis=0)
            ds[i:i + F] = value
        h.attrs.modify("num_frames", i + F)  # commit marker, written in place after the frames' data
        h.flush()
        self.num_frames = i + F
        self._last_t = float(t[-1])

    @property
    def has_ground_truth(self) -> bool:
        """Whether the capture has (or will get at close) ground-truth points."""
        return self._pending_gt is not None or (self._h5 is not None and "ground_truth/points" in self._h5)

    def set_ground_truth(self, points):
        """Dense surface points, float32 [M, 3] in the world frame [m]."""
        pts = np.asarray(points, dtype=np.float32)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            self._fail(f"ground truth must be a non-empty [M, 3] array, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            self._fail("ground truth has non-finite points")
        if self._h5.swmr_mode:
            self._pending_gt = pts  # SWMR forbids new datasets; written on close
        else:
            self._write_gt(pts)

    def _write_gt(self, pts):
        if "ground_truth/points" in self._h5:
            del self._h5["ground_truth/points"]
        self._h5.create_dataset("ground_truth/points", data=pts, compression="gzip", compression_opts=4)

    def set_provenance(self, **items):
        """Merge items into the provenance attribute (written on close)."""
        self.provenance.update(items)

    def close(self):
        if self._h5 is None:
            return
        swmr = self._h5.swmr_mode
        if "adc" not in self._h5:
            self._create_frame_datasets()  # a capture with no frames is still a valid (empty) capture
        self._h5.close()
        self._h5 = None
        if swmr or self._pending_gt is not None:
            with h5py.File(self.path, "a") as h:
                _write_provenance(h, self.provenance)
                if self._pending_gt is not None:
                    if "ground_truth/points" in h:
                        del h["ground_truth/points"]
                    h.create_dataset("ground_truth/points", data=self._pending_gt, compression="gzip",
                                     compression_opts=4)
            self._pending_gt = None
        else:
            with h5py.File(self.path, "a") as h:
                _write_provenance(h, self.provenance)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
