"""Imaging against known answers: analytic point reflectors (millipcd.testing.synthetic) and a real capture."""

import math

import numpy as np
import pytest
import torch

from millipcd.imaging import Backprojector, ImagingConfig, PointCloud, bpcore, image_capture, range_fft
from millipcd.testing.reference_imaging import backproject_reference
from millipcd.radar import C, IWR6843ISK
from millipcd.testing.synthetic import look_at, point_target_adc, write_point_target_capture

RADAR = IWR6843ISK.replace(num_loops=2)
TARGETS = np.array([[3.0, 0.8, 0.3], [5.0, -1.5, -0.4], [1.5, 0.1, -0.2]])


def voxel_tolerance(bp: Backprojector, point) -> np.ndarray:
    """Half-diagonal of the voxel around ``point`` [m] plus one range step: 'within one voxel'."""
    r = np.linalg.norm(point)
    g = bp.grid
    return np.hypot(np.hypot(g.ranges[1] - g.ranges[0], r * (g.azimuths[1] - g.azimuths[0])),
                    r * (g.elevations[1] - g.elevations[0]))


@pytest.mark.parametrize("distance", [0.7, 2.0, 4.33, 9.1])
def test_range_fft_peak_at_beat_frequency(distance):
    adc = point_target_adc(RADAR, [[distance, 0, 0]], np.eye(4))
    prof, ranges = range_fft(adc[0, 0, 0, 0], RADAR, window="hann")
    f_beat = 2 * distance * RADAR.slope / C
    expected_bin = f_beat / RADAR.sample_rate * RADAR.num_samples
    assert abs(int(np.argmax(np.abs(prof))) - expected_bin) <= 0.5 + 1e-9
    assert abs(ranges[np.argmax(np.abs(prof))] - distance) <= RADAR.range_resolution / 2 + 1e-9


def test_fast_backprojection_equals_algorithm_1():
    adc = point_target_adc(RADAR, TARGETS, np.eye(4), noise_std=1e-3, seed=1)
    bp = Backprojector(RADAR)
    mag, _ = bp.image(adc)
    ref = backproject_reference(adc[0], RADAR)
    np.testing.assert_allclose(mag[0].numpy(), np.abs(ref), atol=1e-5 * np.abs(ref).max())


def test_image_peaks_within_one_voxel_of_each_reflector():
    bp = Backprojector(RADAR)
    grid_points = bp.grid.points()
    for target in TARGETS:
        adc = point_target_adc(RADAR, [target], np.eye(4))
        mag, _ = bp.image(adc)
        peak = grid_points[np.unravel_index(int(mag[0].argmax()), bp.grid.shape)]
        assert np.linalg.norm(peak - target) <= voxel_tolerance(bp, target)


def test_detection_finds_every_reflector_and_few_ghosts():
    adc = point_target_adc(RADAR, TARGETS, np.eye(4), noise_std=1e-3, seed=2)
    bp = Backprojector(RADAR)
    keep = bp.detect(*bp.image(adc))[0].numpy()
    pts = bp.grid.points()[keep]
    for target in TARGETS:
        assert np.min(np.linalg.norm(pts - target, axis=1)) <= voxel_tolerance(bp, target)
    assert len(pts) <= 2 * len(TARGETS)


def test_pure_noise_gives_almost_no_points():
    rng = np.random.default_rng(0)
    adc = (rng.standard_normal((8,) + RADAR.frame_shape) + 1j * rng.standard_normal((8,) + RADAR.frame_shape))
    bp = Backprojector(RADAR)
    keep = bp.detect(*bp.image(adc.astype(np.complex64)))
    # 12 dB over the noise floor: ~1e-7 false alarms per voxel, 8 frames x 64k voxels
    assert int(keep.sum()) <= 2


def test_amplitude_modes():
    peaks = {}
    for mode in ("compensated", "paper"):
        bp = Backprojector(RADAR, ImagingConfig(amplitude=mode))
        near, far = bp.grid.ranges[28], bp.grid.ranges[136]          # on voxel centres: no straddle loss
        peaks[mode] = [float(bp.image(point_target_adc(RADAR, [[r, 0, 0]], np.eye(4)))[0].max()) for r in (near, far)]
    # compensated: equal reflectors image equally at any range; paper: a further 1/d^2 on top of the echo's 1/d^2
    assert peaks["compensated"][0] == pytest.approx(peaks["compensated"][1], rel=0.05)
    assert peaks["paper"][0] / peaks["paper"][1] == pytest.approx((far / near) ** 4, rel=0.05)


def _trajectory(n=24):
    poses = []
    for i in range(n):
        s = i / (n - 1)
        pos = np.array([0.2 + 0.8 * s, -0.5 + 1.0 * s, 1.2 + 0.1 * np.sin(3 * s)])
        poses.append(look_at(pos, [4.0, 0.3 * np.cos(2 * s), 1.0]))
    return np.stack(poses)


WORLD_TARGETS = np.array([[4.0, 0.6, 1.3], [5.5, -1.0, 0.9], [3.0, -0.8, 1.1], [6.0, 1.2, 1.5]])


@pytest.fixture(scope="module")
def moving_capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("img") / "moving.capture.h5"
    return write_point_target_capture(path, RADAR, WORLD_TARGETS, _trajectory(), noise_std=1e-3, seed=4)


@pytest.mark.parametrize("mode", ["frame", "world"])
def test_moving_radar_puts_reflectors_where_they_are(moving_capture, mode):
    cloud = image_capture(moving_capture, mode=mode, progress=False)
    bp = Backprojector(RADAR)
    assert len(cloud) > 0
    for target in WORLD_TARGETS:
        d = np.linalg.norm(cloud.xyz - target, axis=1)
        assert d.min() <= voxel_tolerance(bp, target - [0.5, 0, 1.2])
    # most points are near some reflector (elevation is coarse: 2 rows of virtual antennas)
    nearest = np.min(np.linalg.norm(cloud.xyz[:, None] - WORLD_TARGETS[None], axis=2), axis=1)
    assert np.median(nearest) < 0.35
    if mode == "frame":
        assert set(np.unique(cloud.frame)) <= set(range(24)) and len(np.unique(cloud.frame)) > 20


def test_frame_range_and_cli(moving_capture, tmp_path, capsys):
    from millipcd.cli.main import main

    sub = image_capture(moving_capture, frames="5:9", progress=False)
    assert set(np.unique(sub.frame)) <= {5, 6, 7, 8}
    out = tmp_path / "coarse.ply"
    assert main(["image", str(moving_capture), "-o", str(out), "--frames", "5:9", "--no-progress"]) == 0
    assert "points" in capsys.readouterr().out
    back = PointCloud.load(out)
    np.testing.assert_allclose(back.xyz, sub.xyz)
    np.testing.assert_array_equal(back.frame, sub.frame)
    assert main(["image", str(moving_capture), "-o", str(out), "--frames", "50:60"]) == 1
    assert "selects no frames" in capsys.readouterr().err


def test_real_dca1000_range_peaks(real_captures):
    """Minimal reader of the shared IWR6843ISK + DCA1000 capture; the full reader is hardware.dca1000."""
    d = real_captures / "iwr6843isk_dca1000_mmwave_eyes"
    raw = np.fromfile(d / "adc_data.bin", dtype="<i2").reshape(-1, 4)      # [I(n), I(n+1), Q(n), Q(n+1)]
    iq = np.empty((raw.shape[0], 2), np.complex64)
    iq[:, 0] = raw[:, 0] + 1j * raw[:, 2]
    iq[:, 1] = raw[:, 1] + 1j * raw[:, 3]
    adc = iq.reshape(1, 85, 3, 4, 512)                                      # frame, loop, tx, rx, sample
    assert adc[0, 0, 0, 0, 0] == 81 - 11j and adc[0, 84, 2, 3, 511] == 9397 - 4882j
    prof, ranges = range_fft(adc, window="hann", sample_rate=4e6, slope=29.837e12)
    power = (np.abs(prof) ** 2).mean(axis=(0, 1, 2, 3))
    maxima = [k for k in range(1, 511) if power[k] > power[k - 1] and power[k] > power[k + 1]]
    top = sorted(maxima, key=lambda k: -power[k])[:3]
    assert top == [40, 27, 3]
    assert ranges[40] == pytest.approx(1.57, abs=0.005)
    # one-sided spectrum: positive beat frequencies only (TI sign convention); README's figure removes DC
    prof, _ = range_fft(adc, window="hann", sample_rate=4e6, slope=29.837e12, remove_dc=True)
    power = (np.abs(prof) ** 2).mean(axis=(0, 1, 2, 3))
    assert power[1:256].sum() / power[257:].sum() == pytest.approx(19.66, rel=0.01)


def test_range_fft_needs_a_range_axis_in_metres():
    # without fs and S there is no range axis: an error, not bin indices that read as metres
    with pytest.raises(ValueError, match="sample_rate and slope"):
        range_fft(np.ones(16, np.complex64))
    _, ranges = range_fft(np.ones(16, np.complex64), sample_rate=4e6, slope=29.837e12, pad=2)
    assert ranges[1] == pytest.approx(299_792_458.0 * 4e6 / (2 * 29.837e12 * 32))


def test_sparse_local_maximum_equals_dense_max_pool():
    import torch

    rng = np.random.default_rng(5)
    bp = Backprojector(RADAR)
    mag = torch.as_tensor(rng.random((2,) + bp.grid.shape), dtype=torch.float32)
    candidates = mag > 0.7
    dense = candidates & (mag >= torch.nn.functional.max_pool3d(mag[:, None], 3, stride=1, padding=1)[:, 0])
    sparse = bpcore.is_local_max(mag, candidates)
    assert int(dense.sum()) > 100
    assert torch.equal(dense, sparse)


@pytest.fixture(scope="module")
def room_frames():
    """complex64 [6, loop, tx, rx, sample]: a box room's reflectors (many points, many near-ties) from 6 poses."""
    from millipcd.testing.synthetic import box_room_reflectors

    targets = box_room_reflectors((5.0, 4.0, 3.0), spacing=0.4, seed=0)
    poses = np.stack([look_at([0.5 + 0.1 * i, 2.0, 1.3], [5.0, 2.0 + 0.1 * i, 1.3]) for i in range(6)])
    return point_target_adc(RADAR, targets, poses, noise_std=1e-4, seed=0)


def test_float32_image_detects_what_the_float64_image_does(room_frames):
    bp = Backprojector(RADAR)
    mag64, snr64 = bp.image(room_frames, exact=True)
    keep64 = bp.detect(mag64, snr64)
    mag32, snr32 = bp.image(room_frames)
    # float32 differs, within the error bound that image_detect's margins rest on
    from millipcd.imaging.bpcore import _U

    level = bp.profiles(room_frames).reshape(len(room_frames), -1).abs().max(dim=1).values
    err = (mag32 - mag64).abs().reshape(len(room_frames), -1).double()
    bound = bp._rows.gamma * level[:, None] * bp._l1[None].double() + 4 * _U * mag64.reshape(len(room_frames), -1)
    assert (err > 0).any() and bool((err <= bound).all())
    mag, snr, keep = bp.image_detect(room_frames)
    assert int(keep64.sum()) > 200
    assert torch.equal(keep, keep64)
    assert torch.equal(mag[keep], mag64[keep]) and torch.equal(snr[keep], snr64[keep])
    assert torch.equal(bp.detect(mag, snr), keep)     # the returned image gives its own mask


def test_a_threshold_between_float32_and_float64_is_decided_in_float64(room_frames):
    """The SNR threshold set exactly at a detected voxel's float64 SNR, which float32 puts just below it:
    the float32 image alone drops the voxel, image_detect keeps it."""
    bp = Backprojector(RADAR)
    mag64, snr64 = bp.image(room_frames, exact=True)
    mag32, snr32 = bp.image(room_frames)
    keep64 = bp.detect(mag64, snr64)
    low = keep64 & (snr32 < snr64)
    assert low.any()
    t = float(snr64[low][0])
    db = 20 * math.log10(t)
    while np.float32(10 ** (db / 20)) < np.float32(t):   # the threshold as detect rounds it: exactly t
        db = np.nextafter(db, np.inf)
    bp = Backprojector(RADAR, ImagingConfig(snr_db=float(db)))
    exact = bp.detect(*bp.image(room_frames, exact=True))
    fast = bp.detect(*bp.image(room_frames))
    assert not torch.equal(fast, exact)                  # float32 alone decides this voxel differently
    assert torch.equal(bp.image_detect(room_frames)[2], exact)


def test_neighbour_maximum_excludes_the_voxel_itself():
    rng = np.random.default_rng(6)
    bp = Backprojector(RADAR)
    mag = torch.as_tensor(rng.random((2,) + bp.grid.shape), dtype=torch.float32)
    fi = torch.tensor([0, 1, 1, 0])
    vox = torch.tensor([0, 5, bp.grid.size - 1, 31 * 9 * 7 + 9 * 4 + 3])
    nb = bpcore.neighbour_max(mag, fi, vox)
    padded = np.pad(mag.numpy(), ((0, 0), (1, 1), (1, 1), (1, 1)), constant_values=-np.inf)
    for k in range(len(fi)):
        r, a, e = np.unravel_index(int(vox[k]), bp.grid.shape)
        cube = padded[int(fi[k]), r:r + 3, a:a + 3, e:e + 3].copy()
        cube[1, 1, 1] = -np.inf
        assert float(nb[k]) == cube.max()
