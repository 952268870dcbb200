"""Folder-per-position recordings -> one Capture: one DCA1000 ``adc_data.bin`` per radar position.

A synthetic-aperture recording moves the board to fixed positions and records one (or more) frames at each;
every position becomes a frame of the Capture, with its ``world_T_radar``. Two ways to say where a
position is:

* a grid (``import_grid``): ``FOLDER/<h>/<s>/adc_data.bin`` with ``h = 1..H`` horizontal stops (1 = the
  left-most seen from behind the radar, facing the scene) and ``s = 1..S`` vertical positions (1 = the
  bottom one), a horizontal step ``step_h`` and a vertical step ``step_v`` [m]. The world frame is the radar
  frame at the centre of the grid (+x boresight, +y left, +z up), so position (h, s) sits at
  ``(0, -(h - (H+1)/2) step_h, (s - (S+1)/2) step_v)`` with the board's orientation unchanged;
* a pose file (``import_positions``): the ``adc_data.bin`` files found under FOLDER in natural order
  (numeric path components compared as numbers) and a TUM file ``t x y z qx qy qz qw`` with one line per
  file, each line the radar's pose in the world frame (``world_T_radar``, used as is).

Transmitter order within a frame (``chirp_order``): "interleaved" (chirp ``c = loop * n_tx + tx``, TI's
TDM-MIMO frame of chirpCfg 0..n_tx-1 looped) or "blocked" (``c = tx * n_loops + loop``: all chirps of the
first TX, then those of the next), which is what the authors of ``iwr6843isk_sar_grid_zhuoming34`` read.

Defaults for that recording (``GRID_DEFAULTS``; how each was established is in ``ESTABLISHED``):
the radar profile ``hardware/configs/iwr6843isk_sar_grid_zhuoming34.cfg``, chirps interleaved, and the
vertical step found by focusing the chair (``millipcd.workflows.real_grid.focus_scan``), the horizontal
step the authors' (which the data bound only from below).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from hardware.dca1000 import AdcFormat, AdcRecording
from hardware.ticfg import load_setup
from millipcd.rangefft import range_spectrum

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
ZHUOMING34_CONFIG = CONFIG_DIR / "iwr6843isk_sar_grid_zhuoming34.cfg"
CHIRP_ORDERS = ("interleaved", "blocked")
HALF_WAVELENGTH_62GHZ = 299_792_458.0 / 62e9 / 2   # 2.418 mm, the IWR6843ISK's antenna unit

# Defaults for iwr6843isk_sar_grid_zhuoming34 (see ESTABLISHED and docs/real_grid_scan.md).
GRID_DEFAULTS = {
    "config": ZHUOMING34_CONFIG,
    "chirp_order": "interleaved",
    "step_v": HALF_WAVELENGTH_62GHZ,          # [m] between vertical positions s and s+1
    "step_h": 8 * HALF_WAVELENGTH_62GHZ,      # [m] between horizontal stops h and h+1
}
ESTABLISHED = {
    "chirp_order": "measured: in every position file (e.g. sardata/2/32) the mean range profile of the even "
                   "chirps differs from that of the odd chirps by 123-153 % of the overall mean, the first 32 "
                   "chirps from the last 32 by 0.6-2 % (chirps 0, 4, 8... from 2, 6, 10... by 0.6-0.9 %): the "
                   "two TX alternate chirp by chirp (interleave_evidence); TX1 first as TI's chirpCfg 0 is",
    "step_v": "focus (millipcd.workflows.real_grid.focus_scan 'v'): the chair's coherent peak over stop 2's 64 "
              "positions is highest at lambda/2 = 2.418 mm (186.2; 185.6 at 0.95, 184.0 at 1.05, 172.4 at 1.2, "
              "141.4 at 1.4 lambda/2); the authors' 'uniform half-wavelength array' confirmed to about +-5 %",
    "step_h": "the authors' 8 lambda/2 = 19.34 mm (the three stops make one 24-channel array); the data only "
              "bound it below: the chair's peak (focus_scan 'h') is 49.9 at 0, 150.7 at 4, 164.5 at 7, 165.9 at "
              "8 and within 1.3 % of that up to 16 lambda/2 (the chair is near boresight, where the stop "
              "spacing hardly changes the phase)",
}


def _natural_key(path: Path):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", str(path))]


def grid_files(folder) -> np.ndarray:
    """object array [H, S] of the ``adc_data.bin`` paths of a ``FOLDER/<h>/<s>/`` grid (1-based names).

    Raises ValueError naming the folder when it is not a complete grid."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such recording folder")
    hs = sorted((int(p.name), p) for p in folder.iterdir() if p.is_dir() and p.name.isdigit())
    if not hs:
        raise ValueError(f"{folder}: no numbered position folders (expected FOLDER/<h>/<s>/adc_data.bin)")
    rows = []
    for h, hp in hs:
        ss = sorted((int(p.name), p) for p in hp.iterdir() if p.is_dir() and p.name.isdigit())
        rows.append([h, [s for s, _ in ss], [p / "adc_data.bin" for _, p in ss]])
    h_idx = [r[0] for r in rows]
    if h_idx != list(range(1, len(rows) + 1)):
        raise ValueError(f"{folder}: horizontal stops {h_idx} are not 1..{len(rows)}")
    n_s = len(rows[0][1])
    for h, s_idx, files in rows:
        if s_idx != list(range(1, n_s + 1)):
            raise ValueError(f"{folder / str(h)}: vertical positions {s_idx[:3]}...{s_idx[-3:]} are not 1..{n_s}")
        for f in files:
            if not f.is_file():
                raise ValueError(f"{f}: missing (every position folder needs its adc_data.bin)")
    out = np.empty((len(rows), n_s), dtype=object)
    for i, (_, _, files) in enumerate(rows):
        out[i] = files
    return out


def grid_poses(n_h: int, n_s: int, step_h: float, step_v: float) -> np.ndarray:
    """float64 [H, S, 4, 4] world_T_radar of a grid, world = the radar frame at the grid centre [m]."""
    T = np.broadcast_to(np.eye(4), (n_h, n_s, 4, 4)).copy()
    h = np.arange(1, n_h + 1)[:, None]
    s = np.arange(1, n_s + 1)[None, :]
    T[..., 1, 3] = -(h - (n_h + 1) / 2) * step_h      # stop 1 is the left-most: +y
    T[..., 2, 3] = (s - (n_s + 1) / 2) * step_v       # position 1 is the bottom one
    return T


def read_position(path, radar, fmt: AdcFormat, chirp_order: str = "interleaved") -> np.ndarray:
    """complex64 [frame, loop, tx, rx, sample] of one position's DCA1000 file (``chirp_order`` as above)."""
    if chirp_order not in CHIRP_ORDERS:
        raise ValueError(f"chirp order {chirp_order!r}: expected one of {', '.join(CHIRP_ORDERS)}")
    rec = AdcRecording(path, radar, fmt, quiet=True)
    if rec.dropped_bytes:
        raise ValueError(f"{rec.report()}: a position file must hold whole frames (wrong config?)")
    adc = rec.read()
    if chirp_order == "blocked":
        F, L, T, R, N = adc.shape
        adc = np.ascontiguousarray(adc.reshape(F, T, L, R, N).swapaxes(1, 2))
    return adc


def interleave_evidence(adc_frame: np.ndarray) -> dict:
    """How well two ways of splitting a static frame's chirps agree, from complex64 [chirp, rx, sample].

    Returns the norm of the difference of the group means over all range bins (Hann-windowed range FFT),
    relative to the norm of the overall mean: ``even_odd`` (chirps 0, 2, 4... against 1, 3, 5...),
    ``halves`` (the first half against the second) and ``within_parity`` (chirps 0, 4, 8... against
    2, 6, 10...). In a static scene chirps of the same TX are identical up to noise, chirps of different TX
    are not: interleaved TX give a large ``even_odd`` and small ``halves``; blocked TX the opposite."""
    x = np.asarray(adc_frame)
    prof = range_spectrum(x, "hann").reshape(x.shape[0], -1)
    ref = np.linalg.norm(prof.mean(0))
    half = x.shape[0] // 2

    def rel(a, b):
        return float(np.linalg.norm(prof[a].mean(0) - prof[b].mean(0)) / ref)

    return {"even_odd": rel(slice(0, None, 2), slice(1, None, 2)), "halves": rel(slice(0, half), slice(half, None)),
            "within_parity": rel(slice(0, None, 4), slice(2, None, 4))}


def _write(output, radar, frames, poses, times, provenance, overwrite, log, gt_points=None):
    import sys

    from tqdm import tqdm

    from millipcd.capture import CaptureWriter

    with CaptureWriter(output, radar=radar, source="iwr6843", provenance=provenance, overwrite=overwrite) as w:
        if gt_points is not None:
            w.set_ground_truth(gt_points)
        for k, (adc, T) in enumerate(tqdm(list(zip(frames, poses)), desc="positions", unit="pos",
                                         disable=len(poses) < 50 or not sys.stderr.isatty(), leave=False)):
            w.append(adc(), times[k], T)
    log(f"{output}: {len(poses)} frame{'s' if len(poses) != 1 else ''} written")


def import_grid(folder, output, config=None, chirp_order: str | None = None, step_h: float | None = None,
                step_v: float | None = None, positions: tuple[int, int] | None = None, cloud=None,
                overwrite: bool = False, log=print) -> dict:
    """Write ``output`` (a *.capture.h5, source "iwr6843"): one frame per grid position, ordered stop by
    stop (h = 1..H), bottom to top within a stop; ``t`` = i * frame_period (the recording has no times).

    ``config`` (TI .cfg / mmWave Studio JSON), ``chirp_order``, ``step_h`` and ``step_v`` [m] default to
    ``GRID_DEFAULTS``. ``positions = (n_h, n_s)`` keeps the centre n_h stops and the centre n_s vertical
    positions (a reduced aperture for quick runs); the world frame stays the centre of the full grid.
    ``cloud``: float [M, 3] points in the world frame (e.g. a depth camera's) stored as ground truth.
    Returns a report dict.
    """
    from millipcd import __version__

    if Path(output).exists() and not overwrite:
        raise FileExistsError(f"{output}: exists (pass --overwrite to replace it)")
    config = Path(config) if config is not None else GRID_DEFAULTS["config"]
    chirp_order = chirp_order or GRID_DEFAULTS["chirp_order"]
    step_h = GRID_DEFAULTS["step_h"] if step_h is None else float(step_h)
    step_v = GRID_DEFAULTS["step_v"] if step_v is None else float(step_v)
    if not (np.isfinite(step_h) and np.isfinite(step_v) and step_h >= 0 and step_v >= 0):
        raise ValueError(f"grid steps must be finite and >= 0 (got step_h {step_h}, step_v {step_v})")
    if chirp_order not in CHIRP_ORDERS:
        raise ValueError(f"chirp order {chirp_order!r}: expected one of {', '.join(CHIRP_ORDERS)}")
    setup = load_setup(config)
    files = grid_files(folder)
    n_h, n_s = files.shape
    poses = grid_poses(n_h, n_s, step_h, step_v)
    if positions is not None:
        kh, ks = int(positions[0]), int(positions[1])
        if not (1 <= kh <= n_h and 1 <= ks <= n_s):
            raise ValueError(f"{folder}: positions {kh} x {ks} do not fit the {n_h} x {n_s} grid")
        h0, s0 = (n_h - kh) // 2, (n_s - ks) // 2
        files, poses = files[h0:h0 + kh, s0:s0 + ks], poses[h0:h0 + kh, s0:s0 + ks]
    flat_files = list(files.reshape(-1))
    flat_poses = poses.reshape(-1, 4, 4)
    # every file must decode to exactly one frame: check all before writing anything
    per_file = []
    for f in flat_files:
        rec = AdcRecording(f, setup.radar, setup.adc_format, quiet=True)
        if rec.num_frames != 1 or rec.dropped_bytes:
            raise ValueError(f"{f}: {f.stat().st_size} bytes are not one frame of {rec.frame_bytes} bytes "
                             f"({setup.radar.num_loops} loops x {setup.radar.num_tx} TX x {setup.radar.num_rx} RX x "
                             f"{setup.radar.num_samples} samples); wrong config?")
        per_file.append(f)
    radar = setup.radar
    times = np.arange(len(flat_files)) * radar.frame_period
    provenance = {"generator": f"millipcd {__version__} hw import-grid", "folder": str(folder), "config": str(config),
                  "adc_layout": setup.adc_format.layout, "chirp_order": chirp_order,
                  "grid": {"stops": int(files.shape[0]), "positions_per_stop": int(files.shape[1]),
                           "full_grid": [int(n_h), int(n_s)], "step_h_m": step_h, "step_v_m": step_v},
                  "frame_order": "stop by stop (h ascending, left to right seen from behind), bottom to top",
                  "world_frame": "radar frame at the centre of the full grid (+x boresight, +y left, +z up)",
                  "frame_time": "i * frame_period (nominal: the recording has no timestamps)",
                  "files": [str(Path(f).relative_to(folder)) for f in flat_files]}
    gt = None
    if cloud is not None:
        gt = np.asarray(cloud, dtype=np.float32).reshape(-1, 3)
        provenance["ground_truth"] = f"{len(gt)} points given in the world frame"

    def reader(f):
        return lambda: read_position(f, radar, setup.adc_format, chirp_order)[0]

    _write(output, radar, [reader(f) for f in per_file], flat_poses, times, provenance, overwrite, log, gt)
    return json.loads(json.dumps({"output": str(output), "frames": len(flat_files), "grid": provenance["grid"],
                                  "chirp_order": chirp_order, "config": str(config)}))


def position_files(folder) -> list[Path]:
    """Every ``adc_data.bin`` under ``folder``, in natural order (numeric path parts compared as numbers)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such recording folder")
    files = sorted(folder.rglob("adc_data.bin"), key=lambda p: _natural_key(p.relative_to(folder)))
    if not files:
        raise ValueError(f"{folder}: no adc_data.bin below it")
    return files


def import_positions(folder, poses, output, config, chirp_order: str = "interleaved", overwrite: bool = False,
                     log=print) -> dict:
    """Folder-per-position recording with a TUM pose file (one line per ``adc_data.bin`` in natural order,
    each the radar's world pose; times from the file) -> ``output``. Every file must hold one frame."""
    from hardware.poses import read_tum
    from millipcd import __version__

    if Path(output).exists() and not overwrite:
        raise FileExistsError(f"{output}: exists (pass --overwrite to replace it)")
    setup = load_setup(config)
    files = position_files(folder)
    track = read_tum(poses)
    if len(track.t) != len(files):
        raise ValueError(f"{poses}: {len(track.t)} poses for {len(files)} adc_data.bin files under {folder}")
    for f in files:
        rec = AdcRecording(f, setup.radar, setup.adc_format, quiet=True)
        if rec.num_frames != 1 or rec.dropped_bytes:
            raise ValueError(f"{f}: {f.stat().st_size} bytes are not one frame of {rec.frame_bytes} bytes; wrong config?")
    radar = setup.radar
    provenance = {"generator": f"millipcd {__version__} hw import-grid --pose-file", "folder": str(folder),
                  "config": str(config), "poses": str(poses), "adc_layout": setup.adc_format.layout,
                  "chirp_order": chirp_order, "files": [str(f.relative_to(folder)) for f in files]}

    def reader(f):
        return lambda: read_position(f, radar, setup.adc_format, chirp_order)[0]

    _write(output, radar, [reader(f) for f in files], track.world_T_phone, track.t, provenance, overwrite, log)
    return {"output": str(output), "frames": len(files), "poses": str(poses), "chirp_order": chirp_order}


def stack_rows(capture, output, rows: int = 2, overwrite: bool = False, log=print) -> Path:
    """A Capture whose frame k is positions ``rows*k .. rows*k + rows - 1`` of the grid ``capture`` as one
    frame of a taller virtual array: their channels side by side along the TX axis, the radar's active TX
    repeated ``rows`` times, copy j moved by 2 j times the step between the positions (in the first one's
    radar frame), at the first position's pose. Twice the step: moving the board moves its TX and RX, which
    lengthens the round trip by 2 s sin(angle) for a step s, as moving the TX alone by 2 s does (the far-field
    phase; the near-field difference is of order s^2 / R). Why: a recording with TX1 and TX3 only has one row of virtual
    channels, so a single position has no elevation aperture and its frame-mode points spread evenly above
    and below boresight; two positions half a wavelength apart vertically make the elevated row that TX2
    gives every frame of the IWR6843ISK the network was trained on (with twice its elevation baseline for a
    half-wavelength step).

    The stacked positions must be consecutive frames one fixed step apart at the same orientation (the
    vertical positions of one stop of ``import_grid``); a one-line error names the capture otherwise.
    adc: complex64 [frame, loop, tx, rx, sample] -> [frame // rows, loop, rows * tx, rx, sample]."""
    from millipcd.capture import Capture, CaptureWriter

    capture, output = Path(capture), Path(output)
    with Capture(capture) as cap:
        poses = np.asarray(cap.world_T_radar)
        radar, n = cap.radar, cap.num_frames
        if rows < 1 or n < rows:
            raise ValueError(f"{capture}: cannot stack {rows} rows of {n} positions")
        steps = [np.linalg.solve(poses[k], np.append(poses[k + 1, :3, 3], 1.0))[:3]
                 for k in range(0, n - n % rows) if k % rows != rows - 1]
        step = steps[0] if steps else np.zeros(3)
        same_turn = np.allclose(poses[1:, :3, :3], poses[:-1, :3, :3], atol=1e-6)
        if steps and (not same_turn or not np.allclose(steps, step, atol=1e-5)):
            raise ValueError(f"{capture}: positions {rows} at a time are not one fixed step apart at one "
                             f"orientation; stack_rows needs consecutive positions of one grid stop")
        tx = radar.tx_positions[list(radar.tx_order)]
        stacked = radar.replace(tx_positions=np.concatenate([tx + 2 * j * step for j in range(rows)]),
                                tx_order=tuple(range(rows * len(tx))), name=f"{radar.name} ({rows} rows)")
        prov = {"generator": "hardware.grid.stack_rows", "source": str(capture), "rows": rows,
                "step_m": [round(float(v), 6) for v in step], "source_provenance": cap.provenance}
        with CaptureWriter(output, radar=stacked, source=cap.source, provenance=prov, overwrite=overwrite) as w:
            if cap.ground_truth is not None:
                w.set_ground_truth(cap.ground_truth)
            for k in range(n // rows):
                adc = np.concatenate([cap.adc[rows * k + j] for j in range(rows)], axis=1)
                w.append(adc, float(cap.t[rows * k]), poses[rows * k])
    log(f"{output}: {n // rows} frames of {rows} stacked positions written")
    return output
