"""A simulated handheld scan of a room, written as a Capture (``millipcd simulate``).

Pipeline per scan: room folder -> handheld trajectory (``sim.trajectory``) -> for every block of
``keyframe_every`` frames, one Sionna trace at the block's middle pose (``sim.raytrace``) plus scatter from
surfaces behind walls (``sim.hidden``) -> every frame of the block synthesised from those paths at its own
pose (``sim.fmcw``: each path carried by its geometry, see ``ReturnPaths``) -> ``CaptureWriter``.
A hand moves 6-24 mm per frame at 50 fps, so a block of 10 frames spans at most ~12 cm around its keyframe;
``tests/sim/test_raytrace.py`` checks carried against re-traced frames.

Capture contents: ``adc`` at the radar config of ``radar_for(config)`` (IWR6843ISK with ``num_loops`` loops,
4 by default instead of 16 to keep synthesis cheap; the frame period is 1/fps), ``t``, ``world_T_radar``
(the *recorded* poses: true poses unless a pose-error model is set), ground truth = the room's
ground-truth points visible along the true trajectory (``scenes.visible_points``), and per frame under
``sim/``: ``path_counts`` int32 [4] and ``path_power`` float32 [4] with an attribute ``columns`` naming
them (``sim.fmcw.PATH_STATS_COLUMNS``: specular, diffuse, through_wall, total; power = sum |a|^2 with
isotropic antennas; read them by name with ``Capture.path_stats``), ``hidden_paths`` int32 (scatterers
behind walls), ``keyframe`` int32 (frame index whose pose was traced).

Behind walls: Sionna's refraction needs five interactions for a return from behind a stud wall (two
faces each way plus the reflection), far beyond the default depth 2, so ``sim.hidden`` adds what lies
behind non-metal walls analytically: the image-source return of every hidden planar face
(``SimConfig.through_wall``, equal to Sionna's depth-5 path) and diffuse scatter (``SimConfig.hidden``).
Single-bounce diffuse scatter comes by default from world-fixed points on every surface (``SimConfig.diffuse
= "fixed"``, ``sim.hidden``): Sionna's own diffuse paths are a fresh random draw at every trace, so the
speckle jumped at each keyframe; the fixed points' returns evolve with the radar's motion across keyframes
(``tests/sim/test_simulate.py``). Sionna's higher-order diffuse paths are kept (about 18 % of the diffuse
power seen through the antennas in the small office; they are still redrawn per trace).

Threads: the next block's keyframe is traced (Sionna, ``sim.hidden``: Dr.Jit and numpy, mostly outside the
GIL) on the main thread, where the scene was built, while a worker synthesises the current block (torch, one
thread): Dr.Jit ray casts from a second thread crashed the LLVM backend now and then. Frames are committed
to the capture a block at a time (``CaptureWriter.append_frames``), so a killed run keeps its last complete
block.

Resuming: the trajectory, traces (Sionna's deterministic solver) and noise (one generator per frame) are
functions of the seed and frame index, so an interrupted run continues at its last committed frame and
gives the same file as an uninterrupted one (up to the last bits of Sionna's multithreaded sums, which
now and then flip a 16-bit rounding).
"""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from millipcd.options import NO_OPTION, nested, option
from millipcd.radar import IWR6843ISK, RadarConfig
from sim.fmcw import DIFFUSE, PATH_STATS_COLUMNS, THROUGH_WALL, FrontEnd, ReturnPaths, Synthesizer
from sim.raytrace import TraceOptions
from sim.trajectory import HandheldStyle, PoseErrorModel, handheld_trajectory, wall_scan_trajectory

if TYPE_CHECKING:
    from sim.hidden import HiddenScatterers


@dataclass(frozen=True)
class SimConfig:
    """Everything that determines a simulated scan besides the room (stored in the provenance). A field's
    metadata (``millipcd.options``) makes its ``millipcd simulate`` option, or says it has none."""

    seconds: float = field(default=15.0, metadata=option("scan duration [s]", lo=0, lo_open=True))
    fps: float = field(default=50.0, metadata=option("frames per second", lo=0, lo_open=True))
    seed: int = field(default=0, metadata=option("seed of trajectory, tracing and noise", lo=0))
    num_loops: int = field(default=4, metadata=option(
        "chirp loops per frame; the board's profile has 16", flag="--loops", lo=1))
    keyframe_every: int = field(default=10, metadata=option(
        "trace one pose per this many frames and carry paths to the others; 1: every frame", lo=1))
    trace: TraceOptions = field(default_factory=TraceOptions, metadata=nested())
    front_end: FrontEnd = field(default_factory=FrontEnd, metadata=NO_OPTION)
    noise: bool = field(default=True, metadata=option("no thermal noise (quantisation stays)", flag="--no-noise"))
    hidden: bool = field(default=True, metadata=option(
        "no diffuse scatter from surfaces behind walls (sim.hidden)", flag="--no-hidden"))
    # [m] between candidate scatter points on hidden surfaces
    hidden_spacing: float = field(default=0.08, metadata=NO_OPTION)
    # world-fixed scatter points scatter the Rayleigh share 1 - exp(-(4 pi sigma cos(theta) / lambda)^2) of their
    # material's rms height sigma at their incidence theta (sim.hidden); off: the material's fixed S at every angle
    incidence_roughness: bool = field(default=True, metadata=option(
        "world-fixed scatter points keep their material's scattering coefficient at every incidence instead of "
        "the Rayleigh share of their rms height along the ray", flag="--fixed-scattering"))
    through_wall: bool = field(default=True, metadata=option(
        "no image returns of faces behind non-metal walls (sim.hidden; Sionna needs depth 5 for them)",
        flag="--no-through-wall"))
    # single-bounce diffuse scatter: "fixed" (world-fixed points of sim.hidden, coherent as the radar moves) |
    # "sionna" (the solver's, a fresh random draw at every keyframe); higher orders: Sionna's
    diffuse: str = field(default="fixed", metadata=option(
        "single-bounce diffuse scatter from Sionna's solver (redrawn at every keyframe) instead of world-fixed "
        "scatter points that stay coherent as the radar moves", flag="--sionna-diffuse", const="sionna"))
    # synthesise only one class: specular | diffuse | through_wall (ReturnPaths.categories; the specularity
    # study's switch)
    paths: str = field(default="all", metadata=NO_OPTION)
    style: HandheldStyle = field(default_factory=HandheldStyle, metadata=nested())
    # None: a free-hand walk; N: a scan facing wall N (wall_scan_trajectory)
    scan_wall: int | None = field(default=None, metadata=NO_OPTION)
    pose_error: PoseErrorModel | None = field(default=None, metadata=option(
        "record poses with phone-like drift and jitter (true poses still drive the tracer)", const=PoseErrorModel))
    gt_fov: tuple[float, float] = field(default=(60.0, 30.0), metadata=NO_OPTION)
    gt_max_range: float = field(default=10.0, metadata=NO_OPTION)

    def __post_init__(self):
        if self.keyframe_every < 1 or self.num_loops < 1:
            raise ValueError(f"SimConfig: keyframe_every and num_loops must be >= 1 "
                             f"(got {self.keyframe_every}, {self.num_loops})")
        if self.diffuse not in ("fixed", "sionna"):
            raise ValueError(f"SimConfig.diffuse must be 'fixed' or 'sionna' (got {self.diffuse!r})")
        if self.paths not in ("all", "specular", "diffuse", "through_wall"):
            raise ValueError(f"SimConfig.paths must be all, specular, diffuse or through_wall (got {self.paths!r})")
        if not (self.fps > 0 and self.seconds > 0):
            raise ValueError(f"SimConfig: fps and seconds must be > 0 (got {self.fps:g}, {self.seconds:g})")

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


def radar_for(config: SimConfig, base: RadarConfig = IWR6843ISK) -> RadarConfig:
    """The radar configuration of a simulated capture: ``base`` with the config's loops and frame rate."""
    return base.replace(num_loops=config.num_loops, frame_period=1.0 / config.fps)


STATS_COLUMNS = {"path_counts": PATH_STATS_COLUMNS, "path_power": PATH_STATS_COLUMNS}


def keyframe_paths(paths: ReturnPaths, hidden: HiddenScatterers | None, world_T_radar, config: SimConfig
                   ) -> tuple[ReturnPaths, int]:
    """A keyframe's traced ``paths`` with what ``config`` adds and keeps: world-fixed single-bounce diffuse
    (``diffuse="fixed"``) and hidden scatter from ``hidden`` (built when any of them is on), through-wall image
    returns, then the ``config.paths`` class (the one path selector: ``ReturnPaths.categories``; what it would
    drop whole is not computed). Returns (paths, number of hidden-scatter paths behind walls among them)."""
    fixed_diffuse = config.diffuse == "fixed" and config.trace.diffuse
    if hidden is not None:
        if fixed_diffuse:
            # Sionna's single-bounce diffuse paths (a fresh random draw at each trace) give way to world-fixed
            # scatter points; its higher-order diffuse paths (~18 % of the diffuse power in the small office) stay
            paths = paths.select(~((paths.kind == DIFFUSE) & (paths.depth == 1)))
        parts = [paths]
        # scatter points are diffuse (seen) or through-wall (hidden); image returns are through-wall
        if (config.hidden or fixed_diffuse) and config.paths != "specular":
            scatter = hidden.paths(world_T_radar, include_visible=fixed_diffuse)
            if not config.hidden:
                scatter = scatter.select((scatter.kind & THROUGH_WALL) == 0)
            parts.append(scatter)
        if config.through_wall and config.paths in ("all", "through_wall"):
            parts.append(hidden.image_paths(world_T_radar))
        paths = ReturnPaths.concat(parts, paths.origin)
    if config.paths != "all":
        paths = paths.select(paths.categories()[config.paths])
    n_hidden = int((((paths.kind & THROUGH_WALL) > 0) & ((paths.kind & DIFFUSE) > 0)).sum())
    return paths, n_hidden


def _noise_seed(seed: int, frame: int) -> int:
    return int(np.random.SeedSequence([seed, frame, 7]).generate_state(1)[0])


def _trace_seed(seed: int, block: int) -> int:
    return int(np.random.SeedSequence([seed, block]).generate_state(1)[0] % (2 ** 31))


def trace_keyframe(tracer, hidden: HiddenScatterers | None, world_T_radar, config: SimConfig, seed: int
                   ) -> tuple[ReturnPaths, int]:
    """One keyframe: ``tracer``'s paths from the pose [4, 4] (the room's frame), traced with ``seed``, and
    what ``keyframe_paths`` adds and keeps; returns (paths, hidden-scatter paths behind walls among them)."""
    paths = tracer.trace(np.asarray(world_T_radar)[:3, 3], seed=seed)
    return keyframe_paths(paths, hidden, world_T_radar, config)


def synthesise_frames(syn: Synthesizer, paths: ReturnPaths, world_T_radar, velocity, frames,
                      config: SimConfig) -> np.ndarray:
    """complex64 [len(frames), loop, tx, rx, sample]: frames ``frames`` (indices into ``world_T_radar``
    [F, 4, 4] and ``velocity`` [F, 3] m/s) synthesised from one keyframe's ``paths``, each with the noise of
    its own generator (seeded by ``config.seed`` and the frame index, so a resumed or re-cut scan draws the
    same noise)."""
    import torch

    adc = np.empty((len(frames),) + syn.radar.frame_shape, np.complex64)
    for j, f in enumerate(frames):
        g = torch.Generator().manual_seed(_noise_seed(config.seed, f))
        adc[j] = syn.frame(paths, world_T_radar[f], velocity[f], generator=g, noise=config.noise)
    return adc


def keyframe_blocks(tracer, hidden: HiddenScatterers | None, syn: Synthesizer, room_T_radar, config: SimConfig,
                    keyframe_every: int, stride: int = 1):
    """The keyframe loop at given poses of a radar that stands still at each (a grid scan; ``simulate`` runs
    the handheld walk's, threaded and resumable): for each block of ``keyframe_every`` consecutive poses of
    ``room_T_radar`` float64 [F, 4, 4] (the room's frame), one trace at the block's middle pose (``tracer``,
    seeded by ``config.seed`` and the block's first index), that keyframe's path set (``keyframe_paths``;
    ``hidden=None``: the paths as traced), and every ``stride``-th pose of the block synthesised from it at its
    own pose (``syn``, zero velocity, noise per ``config.noise`` seeded per frame as in ``simulate``). Yields
    (key index, paths, frames: range of pose indices, adc complex64 [len(frames), loop, tx, rx, sample]); torch
    runs on one thread meanwhile (tiny tensors: one thread is faster than two on a shared machine)."""
    import torch

    poses = np.asarray(room_T_radar, dtype=np.float64)
    n = len(poses)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        still = np.zeros((n, 3))
        for a in range(0, n, keyframe_every):
            block = range(a, min(a + keyframe_every, n))
            key = block[len(block) // 2]
            paths, _ = trace_keyframe(tracer, hidden, poses[key], config, seed=int(config.seed * 100003 + a))
            frames = block[::stride]
            yield key, paths, frames, synthesise_frames(syn, paths, poses, still, frames, config)
    finally:
        torch.set_num_threads(threads)


def visible_ground_truth(room, poses, fov, max_range) -> np.ndarray | None:
    """float32 [M, 3]: the room's ground-truth points visible from any pose (None if the room has none)."""
    if room.ground_truth is None:
        return None
    import scenes

    pts = room.ground_truth[0]
    mask = scenes.visible_points(room, poses, fov=fov, max_range=max_range)
    return pts[mask].astype(np.float32) if mask.any() else None


def simulate(room_dir, out_path, config: SimConfig = SimConfig(), resume: bool = False, overwrite: bool = False,
             progress: bool = True, on_block=None) -> dict:
    """Simulate a scan of the room in ``room_dir`` into ``out_path`` (a ``*.capture.h5``).

    ``on_block(key, paths)``, if given, is called with each keyframe index and the ``ReturnPaths`` that
    synthesise its block (after ``config.paths`` selected them): for studies of which path made what.

    Returns figures: frames written, wall and CPU time (all threads of this process) and frames per
    second of each, time spent tracing (+ hidden scatter, on the main thread, overlapped with the previous
    block's synthesis), waiting for that synthesis, and synthesising (on a worker thread; frames are committed
    a block of ``keyframe_every`` at a time).
    """
    import torch

    from millipcd.capture import Capture, CaptureWriter
    from sim.hidden import HiddenScatterers
    from sim.raytrace import RoomTracer, sionna_versions
    import scenes

    out_path = Path(out_path)
    room = scenes.load(room_dir)
    radar = radar_for(config)
    provenance = {"generator": "millipcd simulate", "seed": config.seed, "room": str(Path(room_dir).resolve()),
                  "room_name": room.name, "config": config.to_dict(), "versions": sionna_versions()}
    if resume and out_path.exists():
        with Capture(out_path, validate=False, truncated_ok=True) as old:
            if old.provenance.get("config") != provenance["config"] or old.provenance.get("room") != provenance["room"]:
                raise ValueError(f"{out_path}: cannot resume, it was simulated with a different room or settings "
                                 "(use --overwrite to start again)")

    if config.scan_wall is None:
        traj = handheld_trajectory(room, config.seconds, config.fps, config.seed, config.style, config.pose_error)
    else:
        traj = wall_scan_trajectory(room, config.scan_wall, config.seconds, config.fps, config.seed,
                                    pose_error=config.pose_error)
    fixed_diffuse = config.diffuse == "fixed" and config.trace.diffuse
    tracer = RoomTracer(room, radar.center_frequency, config.trace)
    behind_walls = config.hidden or config.through_wall or fixed_diffuse
    hidden = HiddenScatterers(room, tracer, spacing=config.hidden_spacing, seed=config.seed,
                              incidence_roughness=config.incidence_roughness) if behind_walls else None
    syn = Synthesizer(radar, config.front_end)
    n, K = len(traj), config.keyframe_every
    import drjit as dr

    threads, dr_threads = torch.get_num_threads(), dr.thread_count()
    # one thread each: synthesis (tiny tensors: one torch thread is ~10x faster than two on a shared 2-core
    # machine) beside tracing (Dr.Jit's LLVM pool on one thread spends ~10 % less CPU time than on two)
    torch.set_num_threads(1)
    dr.set_thread_count(1)
    t_trace = t_synth = t_wait = 0.0
    written = 0
    t_start, cpu_start = time.time(), time.process_time()
    try:
        with CaptureWriter(out_path, radar=radar, source="sim", provenance=provenance, overwrite=overwrite,
                           resume=resume) as w:
            start = w.num_frames
            bar = None
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=n, initial=start, unit="frame", desc=f"simulate {room.name}")
            blocks = list(range(start // K, (n + K - 1) // K)) if start < n else []

            def keyframe(block):
                """(key, paths, stats, hidden count, seconds) of a block: Dr.Jit, on the thread that built the scene."""
                t0 = time.perf_counter()
                key = min(block * K + K // 2, n - 1)
                paths, n_hidden = trace_keyframe(tracer, hidden, traj.world_T_radar[key], config,
                                                 seed=_trace_seed(config.seed, block))
                return key, paths, paths.stats(), n_hidden, time.perf_counter() - t0

            def synthesise(frames, paths):
                """complex64 [frames, loop, tx, rx, sample] of a block and its seconds: torch, on the worker."""
                t0 = time.perf_counter()
                adc = synthesise_frames(syn, paths, traj.world_T_radar, traj.velocity, frames, config)
                return adc, time.perf_counter() - t0

            # Block b is synthesised (torch, one thread) on a worker while the main thread traces block b + 1:
            # two cores busy instead of one in turn. Dr.Jit stays on the main thread, where the scene was built:
            # ray casts from another thread crashed the LLVM backend now and then. The ground truth's
            # visibility (Embree) runs beside the first traces and is written before the first frame (SWMR allows
            # no new dataset after it), so a killed run keeps it; blocks synthesised before it is ready wait in
            # memory (the file is the same; a run killed meanwhile has written no frame yet).
            with ThreadPoolExecutor(max_workers=2, thread_name_prefix="millipcd-sim") as pool:
                # a resumed file cut short may have lost its ground truth: make it again
                gt_job = pool.submit(visible_ground_truth, room, traj.world_T_radar, config.gt_fov,
                                     config.gt_max_range) if start == 0 or not w.has_ground_truth else None
                pending = None   # (frames, key, stats, n_hidden, future of synthesise)
                # synthesised blocks not yet written: the ground truth goes first, and its visibility (a few
                # hundred ms) may still be running; tracing and synthesis go on meanwhile instead of waiting
                unwritten = []

                def commit(frames, key, stats, n_hidden, job, wait_for_ground_truth=False):
                    nonlocal gt_job, t_synth, t_wait
                    t0 = time.time()
                    adc, dt = job.result()
                    t_wait += time.time() - t0
                    t_synth += dt
                    unwritten.append((frames, key, stats, n_hidden, adc))
                    if gt_job is not None:
                        if not (wait_for_ground_truth or gt_job.done()):
                            return
                        gt, gt_job = gt_job.result(), None
                        if gt is not None:
                            w.set_ground_truth(gt)
                    while unwritten:
                        write(*unwritten.pop(0))

                def write(frames, key, stats, n_hidden, adc):
                    nonlocal written
                    extras = {**stats, "hidden_paths": np.int32(n_hidden), "keyframe": np.int32(key)}
                    w.append_frames(adc, traj.t[frames], traj.recorded_T_radar[frames],
                                    {k: np.repeat(np.asarray(v)[None], len(frames), 0) for k, v in extras.items()},
                                    extras_columns=STATS_COLUMNS)
                    written += len(frames)
                    if bar is not None:
                        bar.update(len(frames))
                        bar.set_postfix(fps=f"{written / (time.time() - t_start):.1f}", refresh=False)

                for block in blocks:
                    frames = range(max(block * K, start), min((block + 1) * K, n))
                    key, paths, stats, n_hidden, dt = keyframe(block)
                    t_trace += dt
                    if pending is not None:
                        commit(*pending)
                    if on_block is not None:
                        on_block(key, paths)
                    pending = (frames, key, stats, n_hidden, pool.submit(synthesise, frames, paths))
                if pending is not None:
                    commit(*pending, wait_for_ground_truth=True)
                if gt_job is not None and gt_job.result() is not None:   # no frame to simulate
                    w.set_ground_truth(gt_job.result())
            if bar is not None:
                bar.close()
    finally:
        torch.set_num_threads(threads)
        dr.set_thread_count(dr_threads)
    wall, cpu = time.time() - t_start, time.process_time() - cpu_start
    return {"frames": n, "frames_written": written, "wall_s": round(wall, 3),
            "frames_per_s": round(written / wall, 3) if wall > 0 else None,
            "cpu_s": round(cpu, 3), "frames_per_cpu_s": round(written / cpu, 3) if cpu > 0 else None,
            "trace_s": round(t_trace, 3), "synth_wait_s": round(t_wait, 3), "synth_and_write_s": round(t_synth, 3),
            "path": str(out_path)}
