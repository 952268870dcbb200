"""The one backprojection core (millipcd.imaging.bpcore) under both of its users: per-frame imaging
(Backprojector) and imaging along a trajectory (image_aperture), against analytic point reflectors."""

import numpy as np
import pytest
import torch

from millipcd.imaging import Backprojector, ImagingConfig, PolarGrid, bpcore
from millipcd.imaging.aperture import image_aperture
from millipcd.radar import C, IWR6843ISK
from millipcd.rangefft import range_axis
from millipcd.testing.synthetic import box_room_reflectors, point_target_adc

RADAR = IWR6843ISK.replace(num_loops=2)
# a small grid around the targets: 1.5-2.5 m, +-30 deg azimuth, +-20 deg elevation
CFG = ImagingConfig(r_min=1.5, r_max=2.5, az_limits=(-30.0, 30.0), az_step=2.0, el_limits=(-20.0, 20.0), el_step=5.0)


def rail(n: int) -> np.ndarray:
    """float64 [n, 4, 4]: radar poses on a horizontal rail, 8 virtual elements (lambda/2 each) apart, so that
    the frames' 8-wide virtual arrays join into one 8n-wide aperture."""
    step = 8 * np.ptp(RADAR.virtual_positions[:, 1]) / 7
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, 1, 3] = (np.arange(n) - (n - 1) / 2) * step
    return poses


def voxel_of(grid: PolarGrid, point) -> tuple:
    """The voxel (range, azimuth, elevation indices) whose centre is nearest ``point`` [m]."""
    d = np.linalg.norm(grid.points() - np.asarray(point), axis=-1)
    return np.unravel_index(int(d.argmin()), grid.shape)


def test_a_reflector_peaks_at_its_range_bin_and_angle_in_both_paths():
    """A reflector at range R beats at 2 R S / c (bin 2 R S M / (c fs)) and sits where the phase slope across
    the aperture points: both paths put its peak on the voxel nearest it, the same voxel."""
    target = 2.0 * np.array([np.cos(0.1) * np.cos(np.radians(12)), np.cos(0.1) * np.sin(np.radians(12)), np.sin(0.1)])
    r = np.linalg.norm(target)
    axis = range_axis(RADAR, CFG.pad)
    assert abs(2 * r * RADAR.slope / C / RADAR.sample_rate * len(axis) - r / axis[1]) < 1e-9
    bp = Backprojector(RADAR, CFG)
    want = voxel_of(bp.grid, target)
    one = point_target_adc(RADAR, [target], np.eye(4))
    mag, _ = bp.image(one)
    peak_bp = np.unravel_index(int(mag[0].argmax()), bp.grid.shape)
    ap = image_aperture(one, np.eye(4)[None], RADAR, CFG)
    peak_ap = np.unravel_index(int(ap.magnitude.argmax()), ap.grid.shape)
    assert peak_bp == peak_ap == want
    poses = rail(6)
    wide = image_aperture(point_target_adc(RADAR, [target], poses), poses, RADAR, CFG)
    assert np.unravel_index(int(wide.magnitude.argmax()), wide.grid.shape) == want
    # the 48-wide aperture's main lobe in azimuth is 6x narrower than one frame's 8-wide one
    def lobe(cut):
        return np.count_nonzero(cut >= cut.max() / 2)    # azimuth steps within 6 dB of the peak
    assert 4 * lobe(wide.magnitude[want[0], :, want[2]]) <= lobe(mag[0, want[0], :, want[2]].numpy())


def test_one_frame_is_the_same_image_and_the_same_points_in_both_paths():
    """image_aperture of one frame at the identity pose is the Backprojector's image: float64 images equal
    to rounding, detections equal."""
    targets = np.array([[2.0, 0.3, 0.1], [1.8, -0.5, -0.2], [2.3, 0.0, 0.3]])
    adc = point_target_adc(RADAR, targets, np.eye(4), noise_std=1e-3, seed=3)
    bp = Backprojector(RADAR, CFG)
    mag64, snr64 = bp.image(adc, exact=True)
    ap64 = image_aperture(adc, np.eye(4)[None], RADAR, CFG, exact=True)
    np.testing.assert_allclose(ap64.magnitude, mag64[0].numpy(), rtol=1e-6, atol=1e-6 * float(mag64.max()))
    np.testing.assert_allclose(ap64.snr, snr64[0].numpy(), rtol=1e-6, atol=1e-6 * float(snr64.max()))
    keep = bp.image_detect(adc)[2][0].numpy()
    ap = image_aperture(adc, np.eye(4)[None], RADAR, CFG)
    assert keep.sum() >= len(targets)
    np.testing.assert_array_equal(ap.detect(CFG), keep)
    np.testing.assert_array_equal(ap64.detect(CFG), keep)


def test_aperture_points_are_the_float64_images():
    """A box room seen from a 4-position rail: the float32 image differs from the float64 one within the bound
    that detect_exact rests on, and its points (decided in float64) are exactly the float64 image's."""
    targets = box_room_reflectors((5.0, 4.0, 3.0), spacing=0.4, seed=1) - [0.0, 2.0, 1.5]
    poses = rail(4)
    adc = point_target_adc(RADAR, targets, poses, noise_std=1e-4, seed=1)
    cfg = CFG.replace(r_min=1.0, r_max=4.0)
    im = image_aperture(adc, poses, RADAR, cfg)
    ref = image_aperture(adc, poses, RADAR, cfg, exact=True)
    err = np.abs(im.magnitude.astype(np.float64) - ref.magnitude)
    sigma, level, rows, _ = im.float64_decisions
    l1 = rows.l1.double().numpy().reshape(im.grid.shape)
    bound = rows.gamma * float(level[0]) * l1 + 4 * bpcore._U * ref.magnitude
    assert (err > 0).any() and (err <= bound).all()
    for det in (cfg, cfg.replace(dynamic_range_db=30.0)):
        keep = im.detect(det)
        assert keep.sum() > 20
        np.testing.assert_array_equal(keep, ref.detect(det))
        np.testing.assert_array_equal(im.points(det).intensity, ref.magnitude[keep])


def test_taper_is_zero_at_the_aperture_ends_in_y_and_z():
    y, z = np.meshgrid(np.arange(5) * 1e-3, np.arange(3) * 1e-3, indexing="ij")
    c = np.stack([np.zeros(15), y.ravel(), z.ravel()], axis=1)
    w = bpcore.hann_taper(c).reshape(5, 3)
    np.testing.assert_allclose(w, np.outer([0, 0.5, 1, 0.5, 0], [0, 1, 0]) / 2, atol=1e-15)
    # two rows (the IWR6843ISK's elevation) leave that axis untapered; so do coincident positions
    w = bpcore.hann_taper(np.stack([np.zeros(6), np.tile(np.arange(3) * 1e-3, 2), np.repeat([0, 1e-3], 3)], axis=1))
    np.testing.assert_allclose(w, np.tile([0, 0.5, 0], 2), atol=1e-15)
    np.testing.assert_array_equal(bpcore.hann_taper(c, "none"), np.full(15, 1 / 15))
    with pytest.raises(ValueError, match="hann or none"):
        bpcore.hann_taper(c, "blackman")


def test_a_grid_beyond_the_last_range_bin_is_refused_in_both_paths():
    far = PolarGrid(np.array([1.0, RADAR.max_range + 0.5]), np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match="beyond the last range bin"):
        image_aperture(np.zeros((1,) + RADAR.frame_shape, np.complex64), np.eye(4)[None], RADAR, grid=far)
    with pytest.raises(ValueError, match="beyond the last range bin"):
        bpcore.channel_terms(np.array([[RADAR.max_range]]), float(range_axis(RADAR)[1]), RADAR.num_samples,
                             RADAR.wavelength, "none", np.ones(1))


def test_noise_floor_of_complex_gaussian_noise():
    g = torch.Generator().manual_seed(0)
    x = torch.complex(torch.randn(2, 200_000, generator=g, dtype=torch.float64),
                      torch.randn(2, 200_000, generator=g, dtype=torch.float64)) * torch.tensor([[1.0], [3.0]])
    sigma, level = bpcore.noise_floor(x)
    # std of each of re and im is s: the magnitude's median is s sqrt(2 ln 2), sigma = s sqrt(2)
    np.testing.assert_allclose(sigma.numpy(), np.sqrt(2) * np.array([1.0, 3.0]), rtol=0.01)
    np.testing.assert_array_equal(level.numpy(), x.abs().max(dim=1).values.numpy())
