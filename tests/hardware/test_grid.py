"""hw import-grid on the real grid-scan recording (../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34).

A missing recording skips the tests with a message, and fails them under CI=true (tests/ci.py); the
``grid_dir`` fixture is in tests/conftest.py."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hardware.grid import (GRID_DEFAULTS, HALF_WAVELENGTH_62GHZ, grid_files, grid_poses, import_grid,
                           import_positions, interleave_evidence, read_position)
from hardware.ticfg import load_setup
from millipcd.capture import Capture


@pytest.fixture(scope="session")
def full_capture(grid_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("grid") / "scan.capture.h5"
    import_grid(grid_dir / "sardata", out, log=lambda m: None)
    return out


def test_config_file_is_the_recordings_profile():
    s = load_setup(GRID_DEFAULTS["config"])
    r = s.radar
    assert s.adc_format.layout == "iiqq"
    assert r.tx_order == (0, 2)                         # TX1, TX3 alternating
    assert r.frame_shape == (32, 2, 4, 256)             # 64 chirps x 4 RX x 256 samples per file
    assert r.sample_rate == pytest.approx(2.047e6) and r.slope == pytest.approx(29.982e12)
    assert r.bandwidth == pytest.approx(3.7496e9, rel=1e-3)
    assert r.range_resolution == pytest.approx(0.0400, abs=1e-4)


def test_import_shape_first_samples_and_poses(grid_dir, full_capture):
    with Capture(full_capture) as cap:
        assert cap.num_frames == 192 and cap.source == "iwr6843"
        assert cap.adc.shape == (192, 32, 2, 4, 256)
        # frame 95 = stop 2, position 32. The file's first int16 values are 93 332 -159 -2 -10 -175 436 -143
        # (I0 I1 Q0 Q1 I2 I3 Q2 Q3), so chirp 0, RX 0 starts 93-159j, 332-2j, -10+436j, -175-143j
        f = cap.adc[95]
        np.testing.assert_array_equal(f[0, 0, 0, :4], np.array([93 - 159j, 332 - 2j, -10 + 436j, -175 - 143j]))
        # chirp 1 (TX3, loop 0) and chirp 2 (TX1, loop 1) are where the interleaving says
        raw = np.fromfile(grid_dir / "sardata" / "2" / "32" / "adc_data.bin", "<i2").reshape(64, 4, 128, 4)
        for chirp, (loop, tx) in ((1, (0, 1)), (2, (1, 0)), (63, (31, 1))):
            g = raw[chirp, 2, 0]
            np.testing.assert_array_equal(f[loop, tx, 2, :2], np.array([g[0] + 1j * g[2], g[1] + 1j * g[3]]))
        T = cap.world_T_radar
        u = HALF_WAVELENGTH_62GHZ
        np.testing.assert_allclose(T[0, :3, 3], [0, 8 * u, -31.5 * u])      # stop 1 is the left-most (+y), bottom
        np.testing.assert_allclose(T[191, :3, 3], [0, -8 * u, 31.5 * u])
        np.testing.assert_allclose(T[:, :3, :3], np.broadcast_to(np.eye(3), (192, 3, 3)))
        assert json.loads(json.dumps(cap.provenance))["chirp_order"] == "interleaved"


def test_interleaving_is_measured_chirp_by_chirp(grid_dir):
    radar = load_setup(GRID_DEFAULTS["config"]).radar
    for h, s in ((1, 1), (2, 32), (3, 64)):
        x = read_position(grid_dir / "sardata" / str(h) / str(s) / "adc_data.bin", radar,
                          load_setup(GRID_DEFAULTS["config"]).adc_format)[0]
        ev = interleave_evidence(x.reshape(64, 4, 256))     # chirp-major, as in the file
        assert ev["even_odd"] > 0.8            # even and odd chirps differ: two transmitters
        assert ev["halves"] < 0.05             # first and second half agree: not 32 + 32
        assert ev["within_parity"] < 0.05


def test_blocked_order_regroups_chirps(grid_dir):
    setup = load_setup(GRID_DEFAULTS["config"])
    f = grid_dir / "sardata" / "2" / "32" / "adc_data.bin"
    a = read_position(f, setup.radar, setup.adc_format, "interleaved")[0].reshape(64, 4, 256)   # file order
    b = read_position(f, setup.radar, setup.adc_format, "blocked")[0]                            # [loop, tx, ...]
    np.testing.assert_array_equal(b[5, 0], a[5])        # blocked: TX slot 0 = chirps 0..31
    np.testing.assert_array_equal(b[5, 1], a[32 + 5])   # slot 1 = chirps 32..63


def test_chair_and_wall_ranges_from_the_imported_capture(full_capture):
    from millipcd.workflows.real_grid import profile_peaks, range_profile

    with Capture(full_capture) as cap:
        r, mag = range_profile(cap.adc[95], cap.radar)
        peaks = [p["range_m"] for p in profile_peaks(r, mag, n=4)]
        bin_m = cap.radar.range_resolution
    assert abs(peaks[0] - 1.80) <= bin_m                  # docs/real_grid_scan.md: strongest peak at 1.80 m (the chair)
    assert any(abs(p - 3.16) <= bin_m for p in peaks[:2])  # then 3.16 m (the wall)


def test_aperture_image_focuses_the_chair_at_its_range(full_capture):
    from millipcd.imaging.aperture import image_aperture
    from millipcd.imaging.grid import PolarGrid
    from millipcd.workflows.real_grid import target_places

    with Capture(full_capture) as cap:
        frames = np.arange(192).reshape(3, 64)[:, 24:40:2].reshape(-1)   # 3 x 8 positions around the centre
        g = PolarGrid(np.arange(1.5, 2.1, 0.02), np.radians(np.arange(-20, 21, 4.0)), np.radians(np.arange(-20, 21, 4.0)))
        im = image_aperture(cap.adc[:][frames], cap.world_T_radar[frames], cap.radar, grid=g)
        bin_m = cap.radar.range_resolution
    chair = target_places(im, {"chair": (1.5, 2.1)})["chair"]
    assert abs(chair["range_m"] - 1.80) <= bin_m
    assert abs(chair["azimuth_deg"]) <= 12 and -16 <= chair["elevation_deg"] <= 4   # where the depth image has it


def test_positions_subset_keeps_the_world_frame(grid_dir, tmp_path):
    out = tmp_path / "sub.capture.h5"
    r = import_grid(grid_dir / "sardata", out, positions=(1, 4), log=lambda m: None)
    assert r["frames"] == 4
    with Capture(out) as cap:
        full = grid_poses(3, 64, GRID_DEFAULTS["step_h"], GRID_DEFAULTS["step_v"])
        np.testing.assert_allclose(cap.world_T_radar, full[1, 30:34])
        assert cap.provenance["files"][0] == "2/31/adc_data.bin"


def test_pose_file_import(grid_dir, tmp_path):
    folder = tmp_path / "rec"
    for k, s in enumerate((1, 2, 10)):
        (folder / f"pos{k + 1}").mkdir(parents=True)
        shutil.copy(grid_dir / "sardata" / "1" / str(s) / "adc_data.bin", folder / f"pos{k + 1}" / "adc_data.bin")
    (folder / "pos10").mkdir()   # natural order: pos10 after pos2
    shutil.copy(grid_dir / "sardata" / "3" / "64" / "adc_data.bin", folder / "pos10" / "adc_data.bin")
    tum = tmp_path / "poses.txt"
    tum.write_text("# t x y z qx qy qz qw\n0.0 0 0 0 0 0 0 1\n1.0 0.1 0 0 0 0 0 1\n2.0 0.2 0 0 0 0 0 1\n"
                   "3.5 0.3 0 0 0 0 0.7071068 0.7071068\n")
    out = tmp_path / "posed.capture.h5"
    import_positions(folder, tum, out, GRID_DEFAULTS["config"], log=lambda m: None)
    with Capture(out) as cap:
        assert cap.num_frames == 4
        np.testing.assert_allclose(cap.t, [0, 1, 2, 3.5])
        np.testing.assert_allclose(cap.world_T_radar[3, :3, 3], [0.3, 0, 0])
        np.testing.assert_allclose(cap.world_T_radar[3, :3, 0], [0, 1, 0], atol=1e-6)   # yawed 90 deg
        assert cap.provenance["files"][3] == "pos10/adc_data.bin"
        raw = np.fromfile(grid_dir / "sardata" / "3" / "64" / "adc_data.bin", "<i2")
        assert cap.adc[3][0, 0, 0, 0] == raw[0] + 1j * raw[2]
    tum.write_text("0.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n3.0 0 0 0 0 0 0 1\n4.0 0 0 0 0 0 0 1\n")
    with pytest.raises(ValueError, match="5 poses for 4 adc_data.bin"):
        import_positions(folder, tum, tmp_path / "bad.capture.h5", GRID_DEFAULTS["config"], log=lambda m: None)


def test_bad_input_names_the_file(grid_dir, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such recording folder"):
        grid_files(tmp_path / "nope")
    bad = tmp_path / "grid"
    for h in (1, 2):
        for s in (1, 2):
            (bad / str(h) / str(s)).mkdir(parents=True)
            (bad / str(h) / str(s) / "adc_data.bin").write_bytes(b"\0" * 1000)
    with pytest.raises(ValueError, match=r"1/1/adc_data.bin: 1000 bytes"):
        import_grid(bad, tmp_path / "x.capture.h5", log=lambda m: None)
    (bad / "2" / "2" / "adc_data.bin").unlink()
    with pytest.raises(ValueError, match=r"2/2/adc_data.bin: missing"):
        grid_files(bad)
    with pytest.raises(ValueError, match="do not fit"):
        import_grid(grid_dir / "sardata", tmp_path / "y.capture.h5", positions=(4, 2), log=lambda m: None)


def test_cli_import_grid(grid_dir, tmp_path, capsys):
    from millipcd.cli.main import main

    out = tmp_path / "cli.capture.h5"
    assert main(["hw", "import-grid", str(grid_dir / "sardata"), "-o", str(out), "--positions", "3x2",
                 "--step-v", "0.003"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["frames"] == 6 and report["grid"]["step_v_m"] == 0.003
    for bad in ("3by2", "0x2"):   # argparse checks --positions (millipcd.cli.types style): exit status 2
        with pytest.raises(SystemExit) as e:
            main(["hw", "import-grid", str(grid_dir / "sardata"), "-o", str(out), "--positions", bad, "--overwrite"])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "argument --positions" in err and repr(bad) in err


def test_vertical_step_focuses_the_chair_best_at_half_a_wavelength(full_capture):
    from millipcd.workflows.real_grid import focus_scan

    peaks = {r["factor"]: r["peak"] for r in focus_scan(full_capture, "v", [0.8, 1.0, 1.4])}
    assert peaks[1.0] > peaks[0.8] and peaks[1.0] > 1.2 * peaks[1.4]


def test_stacked_rows_give_the_elevation_a_single_position_lacks(tmp_path):
    """TX1 and TX3 only: one position's virtual channels lie in one row, so its image is flat in elevation;
    two positions half a wavelength apart vertically, stacked by stack_rows, form the two-row array of the
    IWR6843ISK and the image peaks at the target's elevation (the phase step between the rows)."""
    from hardware.grid import stack_rows
    from millipcd.imaging.backprojection import Backprojector
    from millipcd.imaging.grid import ImagingConfig
    from millipcd.radar import IWR6843ISK
    from millipcd.testing.synthetic import write_point_target_capture

    radar = IWR6843ISK.replace(tx_order=(0, 2), num_loops=2)
    poses = grid_poses(1, 4, GRID_DEFAULTS["step_h"], HALF_WAVELENGTH_62GHZ).reshape(-1, 4, 4)
    el = np.radians(12.0)
    target = 2.0 * np.array([np.cos(el), 0.0, np.sin(el)])
    src = write_point_target_capture(tmp_path / "grid.capture.h5", radar, target[None], poses)
    out = stack_rows(src, tmp_path / "rows.capture.h5", log=lambda *_: None)
    cfg = ImagingConfig(r_max=3.0)
    with Capture(src) as one, Capture(out) as two:
        assert two.num_frames == 2 and two.radar.num_tx == 4
        assert np.allclose(two.radar.tx_positions[2:] - two.radar.tx_positions[:2], [0, 0, 2 * HALF_WAVELENGTH_62GHZ])
        assert np.array_equal(two.adc[1][:, 2:], one.adc[3])          # frame 1's upper row is position 3
        for cap, flat in ((one, True), (two, False)):
            bp = Backprojector(cap.radar, cfg)
            mag = bp.image(cap.adc[:1])[0][0].numpy()                      # [Nr, Na, Ne]
            r, a, _ = np.unravel_index(np.argmax(mag), mag.shape)
            profile = mag[r, a]                                            # over elevation
            els = np.degrees(bp.grid.elevations)
            if flat:
                assert profile.min() > 0.9 * profile.max()
            else:
                assert abs(els[np.argmax(profile)] - 12.0) <= np.diff(els).max()
                assert profile.min() < 0.5 * profile.max()
    # two stops of three positions: the second pair would join the top of stop 1 to the bottom of stop 2
    odd = write_point_target_capture(tmp_path / "odd.capture.h5", radar, target[None],
                                     grid_poses(2, 3, GRID_DEFAULTS["step_h"], HALF_WAVELENGTH_62GHZ).reshape(-1, 4, 4))
    with pytest.raises(ValueError, match="odd.capture.h5: positions 2 at a time are not one fixed step apart"):
        stack_rows(odd, tmp_path / "pairs.capture.h5", log=lambda *_: None)
