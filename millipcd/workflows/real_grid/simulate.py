"""The grid's office simulated along the recording's poses, as the training simulator builds a keyframe's
paths (``sim.simulate.keyframe_blocks``: the keyframe loop the benchmarks also run)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def grid_blocks(room, radar, room_poses, config, receiver=None, keyframe_every: int = 16, stride: int = 1,
                hidden_options: dict | None = None):
    """The keyframe loop for ``room`` (a ``scenes.Room``) at a grid's standing poses ``room_poses`` float64
    [F, 4, 4] (the room's frame): the tracer, the world-fixed and hidden scatter (built when ``config`` uses
    them; ``hidden_options``: more ``sim.hidden.HiddenScatterers`` arguments) and the synthesiser at the
    radar's own thermal noise, with ``receiver`` (a ``sim.receiver.Receiver``; default all impairments on).
    Yields ``sim.simulate.keyframe_blocks``' (key index, paths, frames, adc) per block of ``keyframe_every``."""
    from sim.fmcw import FrontEnd, Synthesizer
    from sim.hidden import HiddenScatterers
    from sim.raytrace import RoomTracer
    from sim.receiver import Receiver, noise_rms_for
    from sim.simulate import keyframe_blocks

    tracer = RoomTracer(room, radar.center_frequency, config.trace)
    uses_hidden = config.hidden or config.through_wall or config.diffuse == "fixed"
    hidden = HiddenScatterers(room, tracer, spacing=config.hidden_spacing, seed=config.seed,
                              incidence_roughness=config.incidence_roughness,
                              **(hidden_options or {})) if uses_hidden else None
    # thermal noise at this recording's sample rate (FrontEnd's default is the 7.2 Msps preset's)
    front_end = FrontEnd(adc_noise_rms=noise_rms_for(radar.sample_rate),
                         receiver=receiver if receiver is not None else Receiver())
    yield from keyframe_blocks(tracer, hidden, Synthesizer(radar, front_end), room_poses, config, keyframe_every,
                               stride)


def simulate_grid(room_dir, out_path, radar, world_T_radar, room_T_world, seed: int = 0, rays: int = 20_000,
                  keyframe_every: int = 16, noise: bool = True, progress: bool = False) -> dict:
    """Simulate a static grid scan: one Sionna trace per ``keyframe_every`` positions (the middle one) with
    what the training simulator adds to it (``sim.simulate.keyframe_paths`` at the default ``SimConfig``:
    world-fixed diffuse scatter, hidden scatter and through-wall returns), every position synthesised from
    those paths at its own pose (``sim.fmcw``), written as a Capture whose world frame is the real capture's
    (``world_T_radar`` [F, 4, 4]); ``room_T_world`` [4, 4] places that frame in the room. Ground truth: the
    room's visible surface points, in the capture's world frame."""
    import scenes
    from millipcd.capture import CaptureWriter
    from sim.raytrace import TraceOptions, sionna_versions
    from sim.receiver import noise_rms_for
    from sim.simulate import SimConfig, visible_ground_truth

    room = scenes.load(room_dir)   # the one scene-folder reader; sim takes a scenes.Room
    poses = np.asarray(world_T_radar, dtype=np.float64)
    room_poses = room_T_world @ poses
    config = SimConfig(trace=TraceOptions(rays=rays), seed=seed, noise=noise)
    world_T_room = np.linalg.inv(room_T_world)
    gt = visible_ground_truth(room, room_poses[:: max(1, len(poses) // 8)], (60.0, 30.0), 10.0)
    t0 = time.time()
    with CaptureWriter(out_path, radar=radar, source="sim", overwrite=True, provenance={
            "generator": "millipcd hw grid-scan (simulate_grid)", "room": str(Path(room_dir).resolve()),
            "seed": seed, "rays": rays, "keyframe_every": keyframe_every, "versions": sionna_versions(),
            "adc_noise_rms": noise_rms_for(radar.sample_rate), "config": config.to_dict(),
            "room_T_world": np.asarray(room_T_world).tolist()}) as w:
        if gt is not None:
            w.set_ground_truth((gt @ world_T_room[:3, :3].T + world_T_room[:3, 3]).astype(np.float32))
        for _, _, frames, adc in grid_blocks(room, radar, room_poses, config, keyframe_every=keyframe_every):
            for f, x in zip(frames, adc):
                w.append(x, f * radar.frame_period, poses[f])
    return {"frames": len(poses), "traces": (len(poses) + keyframe_every - 1) // keyframe_every,
            "wall_s": round(time.time() - t0, 1)}
