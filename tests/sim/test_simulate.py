"""`millipcd simulate` end to end on a built-in room: capture contents, resume, CLI, imaging."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from millipcd.capture import Capture, CaptureWriter
from millipcd.cli.main import main
from sim.simulate import SimConfig, simulate


def smooth(room):
    """``room`` with the materials' assumed rms heights unscaled and Lambertian lobes
    (``scenes.materials.build_materials(1.0)``): the mechanics below (coherence, image returns, imaging) were
    measured on those; the fitted roughness scale and backscattering lobe are checked by benchmarks/real_vs_sim.py."""
    from scenes.materials import build_materials

    mats = build_materials(1.0, ("lambertian", 1, 1, 1.0))
    for g in list(room.materials):
        room.materials[g] = mats.get(g, room.materials[g])
    return room


@pytest.fixture(scope="module")
def office(tmp_path_factory):
    import scenes

    d = tmp_path_factory.mktemp("rooms") / "small_office"
    smooth(scenes.builtin("small_office")).save(d, preview=False)
    return d


@pytest.fixture(scope="module")
def office_capture(office, tmp_path_factory):
    out = tmp_path_factory.mktemp("caps") / "office.capture.h5"
    figures = simulate(office, out, SimConfig(seconds=1.0, seed=3), progress=False)
    return out, figures


def test_capture_contents(office_capture, office):
    import scenes

    path, figures = office_capture
    assert figures["frames"] == figures["frames_written"] == 50
    with Capture.open(path) as cap:
        assert cap.source == "sim" and cap.num_frames == 50
        assert cap.radar.num_loops == 4 and cap.radar.frame_period == pytest.approx(0.02)
        assert cap.provenance["seed"] == 3 and "sionna-rt" in cap.provenance["versions"]
        assert np.allclose(np.diff(cap.t), 0.02)
        ex = cap.extras()
        assert ex["path_counts"].shape == (50, 4) and ex["path_power"].shape == (50, 4)
        assert cap.extras_columns()["path_counts"] == ("specular", "diffuse", "through_wall", "total")
        counts, power = cap.path_stats("path_counts"), cap.path_stats("path_power")
        assert np.all(counts["total"] > 0) and np.all(counts["diffuse"] > 0)       # diffuse scattering is on
        # the three classes partition the paths
        assert np.array_equal(counts["specular"] + counts["diffuse"] + counts["through_wall"], counts["total"])
        assert np.allclose(power["specular"] + power["diffuse"] + power["through_wall"], power["total"], rtol=1e-4)
        assert np.all(counts["through_wall"] > 0)      # the office's plasterboard partitions: faces behind them
        assert set(np.unique(ex["keyframe"])) == {5, 15, 25, 35, 45}
        # ground truth: room points seen along the trajectory, a strict subset of the room's
        room = scenes.load(office)
        gt, all_pts = cap.ground_truth, room.ground_truth[0]
        assert 1000 < len(gt) < len(all_pts)
        assert np.max(cKDTree(all_pts).query(gt)[0]) < 1e-4
        # the IF is 16-bit counts, with a noise floor and returns above it
        adc = cap.adc[0]
        assert np.all(adc.real == np.round(adc.real)) and np.abs(adc.real).max() <= 32768
        assert np.std(adc) > 4.0


def test_backprojection_lands_on_the_room(office_capture, office):
    import scenes
    from millipcd.imaging import image_capture

    path, _ = office_capture
    cloud = image_capture(path, mode="frame", progress=False)
    assert len(cloud.xyz) > 60       # 98 measured (world-fixed diffuse: fewer scattered single detections)
    surfaces = cKDTree(scenes.load(office).ground_truth[0])
    d = surfaces.query(cloud.xyz)[0]
    lo, hi = scenes.load(office).bounds
    rnd = np.random.default_rng(0).uniform(lo, hi, size=(len(cloud.xyz), 3))
    d_rnd = surfaces.query(rnd)[0]
    # imaged points sit on the room's surfaces, much closer than random points in the room would
    assert np.median(d) < 0.12 and np.median(d) < 0.5 * np.median(d_rnd)


def test_resume_after_interruption_gives_the_same_capture(office, tmp_path, monkeypatch):
    cfg = SimConfig(seconds=0.4, keyframe_every=5, seed=1)               # 20 frames, 4 keyframes
    full = tmp_path / "full.capture.h5"
    simulate(office, full, cfg, progress=False)
    part = tmp_path / "part.capture.h5"
    append = CaptureWriter.append_frames

    # frames are committed a block (keyframe_every) at a time: dying while frames 10-14 were being made
    # leaves the file at frame 10
    def crash_at_10(self, *a, **kw):
        if self.num_frames == 10:
            raise KeyboardInterrupt
        return append(self, *a, **kw)
    monkeypatch.setattr(CaptureWriter, "append_frames", crash_at_10)
    with pytest.raises(KeyboardInterrupt):
        simulate(office, part, cfg, progress=False)
    monkeypatch.setattr(CaptureWriter, "append_frames", append)
    with Capture.open(part) as c:
        assert c.num_frames == 10 and c.ground_truth is not None
    figures = simulate(office, part, cfg, resume=True, progress=False)
    assert figures["frames_written"] == 10
    with Capture.open(full) as a, Capture.open(part) as b:
        assert b.num_frames == 20
        x, y = np.asarray(a.adc), np.asarray(b.adc)
        # the same samples up to Sionna's multithreaded float sums, which flip the odd 16-bit rounding between
        # two runs (any two runs, resumed or not); a wrong seed, pose or keyframe differs by ~100 %
        for part_ in (slice(0, 10), slice(10, 20)):
            assert np.linalg.norm(x[part_] - y[part_]) <= 1e-3 * np.linalg.norm(x[part_])
        assert np.array_equal(a.world_T_radar, b.world_T_radar) and np.array_equal(a.ground_truth, b.ground_truth)
        extras = a.extras()
        assert all(np.allclose(extras[k], b.extras()[k], rtol=1e-3) for k in extras)
    with pytest.raises(ValueError, match="cannot resume"):
        simulate(office, part, SimConfig(seconds=0.4, keyframe_every=5, seed=2), resume=True, progress=False)


def test_cli_specular_and_diffuse_only(office, tmp_path, capsys):
    counts = {}
    for flag in ("--specular-only", "--diffuse-only"):
        out = tmp_path / f"{flag[2:]}.capture.h5"
        assert main(["simulate", str(office), "-o", str(out), "--seconds", "0.1", "--quiet", "--json", flag]) == 0
        with Capture.open(out) as c:
            assert c.num_frames == 5
            counts[flag] = {k: v[0] for k, v in c.path_stats("path_counts").items()}
    # one path selector (SimConfig.paths): each flag keeps its class only, through-wall returns included
    spec, diff = counts["--specular-only"], counts["--diffuse-only"]
    assert spec["specular"] > 0 and spec["diffuse"] == spec["through_wall"] == 0 and spec["total"] == spec["specular"]
    assert diff["diffuse"] > 0 and diff["specular"] == diff["through_wall"] == 0 and diff["total"] == diff["diffuse"]
    assert main(["simulate", str(tmp_path / "nowhere"), "-o", str(tmp_path / "x.capture.h5")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "room.json" in err[0]


def test_old_captures_read_path_tables_in_the_old_order(tmp_path):
    """Captures written before sim/path_counts named its columns: read in the old order, with a warning."""
    from millipcd.capture import LEGACY_PATH_COLUMNS
    from millipcd.radar import IWR6843ISK

    radar = IWR6843ISK.replace(num_loops=1)
    path = tmp_path / "old.capture.h5"
    with CaptureWriter(path, radar=radar, source="sim") as w:
        for i in range(2):
            w.append(np.zeros(radar.frame_shape, np.complex64), 0.02 * i, np.eye(4),
                     extras={"path_counts": np.array([1, 2, 0, 3 + i], np.int32)})
    with Capture.open(path) as cap:
        assert cap.extras_columns() == {}
        with pytest.warns(UserWarning, match="old order"):
            table = cap.path_stats("path_counts")
        assert tuple(table) == LEGACY_PATH_COLUMNS and list(table["total"]) == [3, 4]
        with pytest.raises(KeyError, match="path_power"):
            cap.path_stats("path_power")


def _consecutive_correlation(path):
    """|<x_f, x_f+1>| / (|x_f| |x_f+1|) of the complex range profiles (all channels) of consecutive frames,
    within blocks and across keyframe boundaries."""
    from millipcd.imaging import range_fft

    with Capture.open(path) as c:
        prof = np.stack([range_fft(np.asarray(c.adc[i]), c.radar)[0].ravel() for i in range(c.num_frames)])
        key = c.extras()["keyframe"]
    cor = np.abs(np.sum(prof[1:] * prof[:-1].conj(), 1)) / (np.linalg.norm(prof[1:], axis=1) * np.linalg.norm(prof[:-1], axis=1))
    boundary = key[1:] != key[:-1]
    return cor[~boundary].mean(), cor[boundary].mean()


def test_fixed_diffuse_scatter_stays_coherent_across_keyframes(office, tmp_path):
    """Single-bounce diffuse scatter from world-fixed points (the default) evolves with the radar's motion
    across a keyframe boundary as within a block; Sionna's diffuse paths are a fresh random draw at every
    trace and decorrelate there. (Depth 1: Sionna's second-order diffuse paths, which the default keeps,
    are still redrawn per trace: with them, measured 0.37 within and 0.23 across.)"""
    from sim.fmcw import FrontEnd
    from sim.raytrace import TraceOptions
    from sim.receiver import Receiver

    figures = {}
    for mode in ("fixed", "sionna"):
        out = tmp_path / f"{mode}.capture.h5"
        # the ideal receiver: its static floor is mostly a board-fixed pattern, the same in every frame,
        # which would correlate consecutive frames whatever the paths do
        simulate(office, out, SimConfig(seconds=1.0, seed=1, noise=False, diffuse=mode, paths="diffuse",
                                        trace=TraceOptions(max_depth=1), front_end=FrontEnd(receiver=Receiver.off())),
                 progress=False)
        figures[mode] = _consecutive_correlation(out)
    within, across = figures["fixed"]
    assert across > 0.85 * within                        # measured 0.323 across, 0.333 within
    s_within, s_across = figures["sionna"]
    # measured 0.181 across, 0.264 within (0.173, 0.403 with the materials' former S: rougher walls give
    # Sionna more diffuse paths per draw, so two independent draws look more alike)
    assert s_across < 0.8 * s_within


def test_default_scan_facing_the_drywall_images_the_hidden_cabinet(tmp_path):
    """At default settings a scan facing the east wall of cabinet_behind_drywall puts coarse points on the
    steel cabinet behind the stud wall (front face x = 4.15 m; the wall's back board is at 4.10 m), about
    twice as many as without the through-wall image returns (a 4 s scan: 69 at default, 20 with Sionna's
    per-trace diffuse, no image returns and no receiver model)."""
    import scenes
    from millipcd.imaging import image_capture

    room = tmp_path / "cabinet"
    smooth(scenes.builtin("cabinet_behind_drywall")).save(room, preview=False)
    counts = {}
    for name, kw in (("default", {}), ("no_image_returns", {"through_wall": False})):
        out = tmp_path / f"{name}.capture.h5"
        simulate(room, out, SimConfig(seconds=1.0, seed=0, scan_wall=1, **kw), progress=False)
        xyz = image_capture(out, progress=False).xyz
        on_cabinet = (xyz[:, 0] > 4.125) & (xyz[:, 0] < 4.45) & (np.abs(xyz[:, 1] - 1.75) < 0.6) \
            & (xyz[:, 2] > 0) & (xyz[:, 2] < 2.0)
        counts[name] = int(on_cabinet.sum())
    assert counts["default"] >= 10 and counts["default"] > 1.5 * counts["no_image_returns"]   # measured 22 and 10


def test_keyframe_blocks_at_standing_poses(plate_room):
    """The grid-scan keyframe loop: one trace per block at its middle pose, and each frame a function of its own
    pose and index only, so every other frame (what the grid benchmarks synthesise with a stride) is the full run's."""
    import torch

    from millipcd.radar import IWR6843ISK
    from scenes import load as load_room
    from sim.fmcw import Synthesizer
    from sim.raytrace import RoomTracer, TraceOptions
    from sim.simulate import keyframe_blocks

    radar = IWR6843ISK.replace(num_loops=2)
    room = load_room(plate_room(2.0))
    config = SimConfig(trace=TraceOptions(rays=20_000, diffuse=False), seed=4)
    tracer = RoomTracer(room, radar.center_frequency, config.trace)
    syn = Synthesizer(radar)
    poses = np.repeat(np.eye(4)[None], 7, axis=0)
    poses[:, 1, 3] = 0.0024 * np.arange(7)           # a vertical line of lambda/2 steps, the plate 2 m ahead
    threads = torch.get_num_threads()
    full = list(keyframe_blocks(tracer, None, syn, poses, config, 4))
    assert torch.get_num_threads() == threads
    assert [b[0] for b in full] == [2, 5] and [list(b[2]) for b in full] == [[0, 1, 2, 3], [4, 5, 6]]
    adc = np.concatenate([b[3] for b in full])
    assert adc.shape == (7, *radar.frame_shape) and adc.dtype == np.complex64
    half = np.concatenate([b[3] for b in keyframe_blocks(tracer, None, syn, poses, config, 4, stride=2)])
    np.testing.assert_array_equal(half, adc[[0, 2, 4, 6]])
    # the plate's return: the range peak at 2 m (within a bin)
    from millipcd.imaging import range_fft

    prof, _ = range_fft(adc[3], radar, pad=1)
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    assert abs(k - radar.beat_frequency(2.0) / radar.sample_rate * radar.num_samples) <= 1.0


def test_tracing_goes_on_while_the_ground_truth_visibility_runs(office, tmp_path, monkeypatch):
    """The ground truth is written before the first frame, but its visibility need not hold up the scan: blocks
    are traced and synthesised meanwhile and written once it is ready (same file)."""
    import threading

    import sim.simulate as sim_simulate

    release, returned, at_third_block = threading.Event(), threading.Event(), []
    real = sim_simulate.visible_ground_truth

    def held_visibility(*a, **k):
        release.wait(60)              # let go by the third keyframe block (the bound only keeps a regression finite)
        out = real(*a, **k)
        returned.set()
        return out

    def on_block(key, paths):
        at_third_block.append(returned.is_set())
        if len(at_third_block) == 3:
            release.set()

    monkeypatch.setattr(sim_simulate, "visible_ground_truth", held_visibility)
    out = tmp_path / "held.capture.h5"
    figures = simulate(office, out, SimConfig(seconds=0.4, keyframe_every=5, seed=1), progress=False, on_block=on_block)
    assert at_third_block[:3] == [False, False, False]
    assert figures["frames_written"] == 20
    with Capture.open(out) as c:
        assert c.num_frames == 20 and c.ground_truth is not None and len(c.ground_truth) > 0
