"""`hw import`: real and synthetic recordings -> Capture (read back exactly as the imaging code reads it)."""

import json

import numpy as np
import pytest

from hardware.dca1000 import encode_frames, read_adc
from hardware.importer import import_capture, visible_points
from hardware.poses import make_pose, write_tum
from hardware.ticfg import radar_to_cfg, read_mmwave_json
from millipcd.capture import Capture
from millipcd.cli.main import main
from millipcd.radar import IWR6843ISK, in_field_of_view
from tests.hardware.motion import trajectory


def test_cli_import_real_capture_static(dca_dir, tmp_path, capsys):
    out = tmp_path / "real.capture.h5"
    rc = main(["hw", "import", "--adc", str(dca_dir / "adc_data.bin"),
               "--config", str(dca_dir / "mmwaveDevice.mmwave.json"), "-o", str(out), "--json"])
    assert rc == 0
    cap_out = capsys.readouterr()
    assert "static identity pose" in cap_out.err and json.loads(cap_out.out)["frames"] == 1
    setup = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json")
    assert "the last 3 of 512 samples of every chirp are corrupt" in cap_out.err
    with Capture.open(out) as cap:
        # the recording's corrupt last 3 samples of each chirp are dropped, and the config says 509 samples
        assert cap.source == "iwr6843" and cap.num_frames == 1 and cap.radar == setup.radar.replace(num_samples=509)
        assert cap.adc.shape == (1, 85, 3, 4, 509)
        np.testing.assert_array_equal(cap.adc[0], read_adc(dca_dir / "adc_data.bin", setup.radar).read()[0][..., :509])
        assert (cap.provenance["trimmed_samples"], cap.provenance["samples_per_chirp_recorded"],
                cap.provenance["trimmed_by"]) == (3, 512, "hardware.importer.corrupt_tail")
        np.testing.assert_array_equal(cap.world_T_radar[0], np.eye(4))
        assert cap.provenance["adc_layout"] == "iiqq"
    # a second run refuses to overwrite; a bad layout name is a one-line error
    assert main(["hw", "import", "--adc", str(dca_dir / "adc_data.bin"),
                 "--config", str(dca_dir / "mmwaveDevice.mmwave.json"), "-o", str(out)]) == 1
    assert "exists" in capsys.readouterr().err


def test_corrupt_tail_of_the_real_frame(dca_dir):
    """The shared DCA1000 frame: samples 509-511 of every chirp are garbage (median magnitude >1e3 counts
    against ~80); ``corrupt_tail`` finds exactly those 3, and none in a clean frame or in one louder sample."""
    from hardware.importer import corrupt_tail

    setup = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json")
    frame = read_adc(dca_dir / "adc_data.bin", setup.radar).read()[0]
    med = np.median(np.abs(frame.reshape(-1, 512)), axis=0)
    assert med[509:].min() > 10 * np.median(med[:509]) > 10 * med[508] / 2
    assert corrupt_tail(frame) == 3
    assert corrupt_tail(frame[..., :509]) == 0
    x = np.random.default_rng(0).normal(size=(4, 256)) * (1 + 0j)
    assert corrupt_tail(x) == 0
    x[:, -2:] *= 1000
    assert corrupt_tail(x) == 2


def test_import_can_keep_or_trim_a_given_number_of_samples(dca_dir, tmp_path):
    cfg = dca_dir / "mmwaveDevice.mmwave.json"
    r0 = import_capture(dca_dir / "adc_data.bin", cfg, tmp_path / "keep.capture.h5", trim_tail=0, log=lambda m: None)
    r5 = import_capture(dca_dir / "adc_data.bin", cfg, tmp_path / "five.capture.h5", trim_tail=5, log=lambda m: None)
    assert (r0["trimmed_samples"], r0["num_samples"], r5["trimmed_samples"], r5["num_samples"]) == (0, 512, 5, 507)
    with Capture.open(tmp_path / "keep.capture.h5") as a, Capture.open(tmp_path / "five.capture.h5") as b:
        assert a.adc.shape[-1] == a.radar.num_samples == 512 and b.adc.shape[-1] == b.radar.num_samples == 507
        assert b.radar.range_bin == pytest.approx(a.radar.range_bin * 512 / 507)
    with pytest.raises(ValueError, match="trim_tail"):
        import_capture(dca_dir / "adc_data.bin", cfg, tmp_path / "bad.capture.h5", trim_tail=512)


def test_real_dca1000_frame_through_import_and_image(dca_dir, tmp_path, capsys):
    """`hw import` -> `image` on the real frame: the cloud's strongest detection sits at the recording's
    known range-FFT peak, bin 40 = 1.57 m (its README: one static scene, peaks at bins 40, 27 and 3),
    within one range bin (0.039 m)."""
    from millipcd.ply import read_ply

    cap = tmp_path / "real.capture.h5"
    assert main(["hw", "import", "--adc", str(dca_dir / "adc_data.bin"),
                 "--config", str(dca_dir / "mmwaveDevice.mmwave.json"), "-o", str(cap)]) == 0
    assert main(["image", str(cap), "-o", str(tmp_path / "real.ply"), "--mode", "frame"]) == 0
    capsys.readouterr()
    pts, attrs = read_ply(tmp_path / "real.ply")
    radar = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json").radar
    assert radar.range_bin == pytest.approx(0.03925, rel=1e-3)
    strongest = pts[np.argmax(attrs["snr_db"])]
    assert abs(np.linalg.norm(strongest) - 40 * radar.range_bin) <= radar.range_bin
    assert strongest[0] > 0                                  # in front of the radar (identity pose)


def test_real_only_adc_samples_image_one_target_not_two(tmp_path):
    """Real-only sampling (adcCfg 2 0): a tone at bin 20 read as complex with zero imaginary part shows
    equally at the mirror bin N - 20 (a ghost at 4.3x the range); the importer stores the analytic signal,
    so the ghost is gone (what is left: the 16-bit rounding of the tone, ~1e-9 of the peak's power)."""
    from millipcd.imaging import range_fft

    radar = IWR6843ISK.replace(num_loops=1, num_samples=64)
    radar_to_cfg(radar).write(tmp_path / "x.cfg")
    n = np.arange(radar.num_samples)
    tone = np.broadcast_to(np.round(3000 * np.cos(2 * np.pi * 20 * n / 64 + 0.3)), (2,) + radar.frame_shape)
    (tmp_path / "adc.bin").write_bytes(encode_frames(tone.astype(np.complex64), "real"))
    rep = import_capture(tmp_path / "adc.bin", tmp_path / "x.cfg", tmp_path / "r.capture.h5", layout="real",
                         log=lambda m: None)
    assert rep["layout"] == "real"
    with Capture.open(tmp_path / "r.capture.h5") as cap:
        assert "real_sampling" in cap.provenance
        power = np.abs(range_fft(cap.adc[0], radar, window="rect")[0]) ** 2
    assert np.all(np.argmax(power, axis=-1) == 20)
    assert power[..., 64 - 20].max() < 1e-6 * power[..., 20].min()
    naive = np.abs(range_fft(tone.astype(np.complex64)[0], radar, window="rect")[0]) ** 2
    assert naive[..., 64 - 20] == pytest.approx(naive[..., 20])            # the ghost it removes


def test_import_with_poses_and_cloud(tmp_path):
    radar = IWR6843ISK.replace(num_loops=2, num_samples=32, frame_period=0.02)
    cfg = radar_to_cfg(radar)
    cfg.write(tmp_path / "x.cfg")
    rng = np.random.default_rng(0)
    F = 60
    adc = rng.integers(-2000, 2000, (F,) + radar.frame_shape) + 1j * rng.integers(-2000, 2000, (F,) + radar.frame_shape)
    # the .cfg streams raw ADC from the demo, which swaps I/Q: write it that way
    (tmp_path / "adc.bin").write_bytes(encode_frames(adc, "qqii") + b"\0" * 100)
    t_phone = np.arange(0, 1.0, 1 / 30)                      # poses over 0 .. 0.967 s
    write_tum(tmp_path / "poses.txt", t_phone, trajectory(t_phone))
    # cloud: points ahead of the first pose's boresight, plus points behind it
    T0 = trajectory([0.0])[0]
    ahead = T0[:3, 3] + np.outer(np.linspace(1, 3, 50), T0[:3, 0])
    behind = T0[:3, 3] - np.outer(np.linspace(1, 3, 50), T0[:3, 0])
    import trimesh
    trimesh.PointCloud(np.vstack([ahead, behind])).export(tmp_path / "cloud.ply")
    logs = []
    rep = import_capture(tmp_path / "adc.bin", tmp_path / "x.cfg", tmp_path / "s.capture.h5",
                         poses=tmp_path / "poses.txt", cloud=tmp_path / "cloud.ply", clock_offset="start",
                         log=logs.append)
    # poses end at 0.967 s: frames 0..48 kept (0.02 s apart), 11 dropped
    assert rep["frames"] == 49 and rep["dropped_after"] == 11 and rep["dropped_bytes"] == 100
    assert any("partial frame of 100 bytes" in m for m in logs)
    with Capture.open(tmp_path / "s.capture.h5") as cap:
        assert cap.num_frames == rep["frames"]
        np.testing.assert_array_equal(np.asarray(cap.adc), adc[:rep["frames"]].astype(np.complex64))
        np.testing.assert_allclose(cap.t, np.arange(rep["frames"]) * 0.02)
        np.testing.assert_allclose(cap.world_T_radar, trajectory(cap.t), atol=1e-4)
        gt = cap.ground_truth
        assert 0 < len(gt) <= 50
        assert np.all((gt - T0[:3, 3]) @ T0[:3, 0] > 0)        # only the points in front were seen


def test_import_estimates_clock_offset_from_motion(tmp_path):
    from tests.hardware.motion import position, simulate

    radar = IWR6843ISK.replace(num_loops=1, num_samples=64, tx_order=(0,))
    radar_to_cfg(radar).write(tmp_path / "x.cfg")
    t_phone = 50.0 + np.arange(0, 11, 1 / 30)
    write_tum(tmp_path / "poses.txt", t_phone, make_pose(np.broadcast_to(np.eye(3), (len(t_phone), 3, 3)),
                                                          position(t_phone - 50)))
    t_radar = np.arange(400) * radar.frame_period
    true_offset = -51.5                                   # the phone started 1.5 s before the radar
    adc = simulate(t_radar - true_offset - 50, radar, [np.array([3.0, 0.5, 1.0]), np.array([4.5, -1, 1.6])],
                   np.random.default_rng(1))
    (tmp_path / "adc.bin").write_bytes(encode_frames(1000 * adc, "qqii"))
    rep = import_capture(tmp_path / "adc.bin", tmp_path / "x.cfg", tmp_path / "s.capture.h5",
                         poses=tmp_path / "poses.txt", log=lambda m: None)
    assert rep["clock_offset_method"].startswith("motion")
    assert abs(rep["clock_offset"] - true_offset) < radar.frame_period
    with Capture.open(tmp_path / "s.capture.h5") as cap:
        truth = position(cap.t - true_offset - 50)
        assert np.abs(cap.world_T_radar[:, :3, 3] - truth).max() < 0.01   # 0.25 m/s x 20 ms = 5 mm per frame


def test_visible_points_fov():
    T = np.eye(4)[None]
    pts = np.array([[2, 0, 0], [2, 3, 0], [2, 0, 1.5], [-2, 0, 0], [12, 0, 0], [2, -3.4, 0.5], [2, 3, 1.5]])
    # the last point: azimuth 56.3 deg, elevation atan(1.5 / hypot(2, 3)) = 22.6 deg (inside 30 deg); the
    # importer once measured elevation in the x-z plane (atan(1.5 / 2) = 36.9 deg) and dropped it, unlike
    # the simulator's ground truth
    np.testing.assert_array_equal(visible_points(pts, T), [True, True, False, False, False, True, True])
    from scenes.visibility import in_field_of_view as scenes_fov
    assert scenes_fov is in_field_of_view          # one implementation for simulated and real ground truth


def test_import_errors(tmp_path, dca_dir):
    with pytest.raises(FileNotFoundError, match="nothing.bin"):
        import_capture(tmp_path / "nothing.bin", dca_dir / "mmwaveDevice.mmwave.json", tmp_path / "o.h5")
    write_tum(tmp_path / "late.txt", np.arange(100, 101, 0.1), trajectory(np.arange(0, 1, 0.1)))
    with pytest.raises(ValueError, match="late.txt: poses cover phone time 100.000..100.900 s, none of the radar"):
        import_capture(dca_dir / "adc_data.bin", dca_dir / "mmwaveDevice.mmwave.json", tmp_path / "o.h5",
                       poses=tmp_path / "late.txt", clock_offset=0.0)
    assert not (tmp_path / "o.h5").exists()
