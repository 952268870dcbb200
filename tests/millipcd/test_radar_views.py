"""``millipcd plot`` and :mod:`millipcd.radar_views`: analytic point targets at known range, speed and azimuth
peak where they are; a tone of known amplitude reads its dBFS; the real DCA1000 frame peaks where its README
says; bad input is one line."""

import json

import numpy as np
import pytest
from PIL import Image

from millipcd.cli.main import main
from millipcd.imaging import adcstats
from millipcd.radar import IWR6843ISK
from millipcd.radar_views import azimuth_row, plot_capture, radar_views
from millipcd.testing.synthetic import point_target_adc, write_point_target_capture

RADAR = IWR6843ISK                      # 16 loops: 1.07 m/s Doppler bins, +-8.56 m/s
NOISE = 5.0                             # counts per sample (complex)


def polar(r, az_deg):
    a = np.deg2rad(az_deg)
    return [r * np.cos(a), r * np.sin(a), 0.0]


# (range [m], azimuth [deg], radial velocity [m/s]): static left and right of boresight, one receding
TARGETS = [(2.5, 20.0, 0.0), (3.2, -35.0, 0.0), (4.0, 0.0, 2 * RADAR.velocity_resolution)]


@pytest.fixture(scope="module")
def target_capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("views") / "targets.capture.h5"
    xyz = np.array([polar(r, a) for r, a, _ in TARGETS])
    vel = np.array([np.asarray(polar(1.0, a)) * v for _, a, v in TARGETS])
    return write_point_target_capture(path, RADAR, xyz, np.eye(4)[None].repeat(2, 0), amplitudes=[400, 400, 400],
                                      noise_std=NOISE, seed=3, velocities=vel)


def nearest_bin(v, r):
    return int(np.argmin(np.abs(v.ranges - r)))


def test_point_targets_peak_at_their_range_speed_and_azimuth(target_capture, tmp_path):
    _, v = plot_capture(target_capture, frame=1, path=tmp_path / "t.png")
    assert v.frame == 1 and v.profile_dbfs.shape == (12, RADAR.num_samples)
    mean = np.mean(10 ** (v.profile_dbfs / 10), axis=0)
    peaks = adcstats.peak_bins(mean, threshold_db=20)
    assert sorted(peaks.tolist()) == sorted(nearest_bin(v, r) for r, _, _ in TARGETS)
    for r, az, speed in TARGETS:
        k = nearest_bin(v, r)
        assert v.velocities[np.argmax(v.doppler_dbfs[:, k])] == pytest.approx(speed, abs=1e-9)
        if speed == 0:   # TDM MIMO turns a moving target's Doppler into an angle error: static ones only
            assert v.angles_deg[np.argmax(v.azimuth_dbfs[:, k])] == pytest.approx(az, abs=1.0)
    assert v.peak("doppler", min_range=3.6) == (pytest.approx(v.ranges[nearest_bin(v, 4.0)]),
                                                pytest.approx(2 * RADAR.velocity_resolution))
    assert v.velocities[len(v.velocities) // 2] == 0
    assert np.diff(v.velocities) == pytest.approx(RADAR.velocity_resolution)
    # the profile is in dBFS on the noise floor's scale: its median over target-free bins is the floor's
    # median of one exponential bin raised to the mean (10 log10(1 / ln 2) = 1.59 dB above)
    free = np.ones(len(mean), bool)
    for r, _, _ in TARGETS:
        free[max(nearest_bin(v, r) - 8, 0):nearest_bin(v, r) + 9] = False
    assert 10 * np.log10(np.median(mean[free])) - v.noise_floor_dbfs == pytest.approx(1.59, abs=0.5)
    assert v.noise_floor_dbfs == pytest.approx(10 * np.log10(np.log(2) * NOISE ** 2 * 1.5 / RADAR.num_samples
                                                             / adcstats.FULL_SCALE ** 2), abs=0.5)
    assert Image.open(tmp_path / "t.png").size == (1300, 900)


def test_a_tone_reads_its_dbfs_and_is_marked_as_leakage():
    k, amp = 3, 1000.0   # counts at an integer bin: 20 log10(1000 / 2^15) = -30.31 dBFS
    n = np.arange(RADAR.num_samples)
    adc = point_target_adc(RADAR, [polar(5.0, 10.0)], np.eye(4), amplitudes=[100], noise_std=NOISE, seed=1)[0]
    adc = adc + (amp * np.exp(2j * np.pi * k * n / RADAR.num_samples)).astype(np.complex64)
    v = radar_views(adc, RADAR)
    assert v.profile_dbfs[:, k] == pytest.approx(20 * np.log10(amp / adcstats.FULL_SCALE), abs=0.05)
    assert v.leakage_dbfs == pytest.approx(-30.31, abs=0.05)
    assert v.leakage_m == pytest.approx(k * RADAR.range_bin, abs=0.1 * RADAR.range_bin)
    assert v.doppler_dbfs[len(v.velocities) // 2, k] == pytest.approx(-30.31, abs=0.1)   # static: zero Doppler


def test_azimuth_row_of_the_isk_is_tx1_and_tx3():
    idx, pos = azimuth_row(RADAR)
    assert idx.tolist() == [0, 1, 2, 3, 8, 9, 10, 11] and np.all(pos[:, 2] == 0)
    assert np.allclose(np.diff(pos[:, 1]), -RADAR.wavelength / 4, rtol=0.01)   # lambda/4: lambda/2 one-way


@pytest.mark.parametrize("kind", ["range", "doppler", "azimuth"])
def test_cli_writes_each_kind(target_capture, tmp_path, capsys, kind):
    out = tmp_path / f"{kind}.png"
    assert main(["plot", str(target_capture), "-o", str(out), "--kind", kind, "--max-range", "5"]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: frame 0 ({kind}); strongest range 2.487 m")
    assert Image.open(out).size[0] > 600


def test_real_dca1000_frame_peaks_where_its_readme_says(real_captures, tmp_path, capsys):
    d = real_captures / "iwr6843isk_dca1000_mmwave_eyes"
    cap = tmp_path / "eyes.capture.h5"
    assert main(["hw", "import", "--adc", str(d / "adc_data.bin"), "--config", str(d / "mmwaveDevice.mmwave.json"),
                 "-o", str(cap)]) == 0
    capsys.readouterr()
    assert main(["plot", str(cap), "--json", "--max-range", "6"]) == 0
    f = json.loads(capsys.readouterr().out)
    assert f["output"] == str(tmp_path / "eyes.frame0.png") and (tmp_path / "eyes.frame0.png").is_file()
    # README: peaks at 1.57 m (strongest), 1.06 m, 0.12 m on 512 samples; the import keeps 509 (3.95 cm bins)
    assert f["range_peak_m"] == pytest.approx(1.57, abs=0.0395)
    assert f["doppler_peak"] == [pytest.approx(f["range_peak_m"]), 0.0]    # "bin 40 sits at zero Doppler"
    assert f["leakage_m"] == pytest.approx(0.12, abs=0.04) and f["leakage_dbfs"] > f["noise_floor_dbfs"] + 30


def test_bad_input_is_one_line(target_capture, tmp_path, capsys):
    for argv, text in ((["--frame", "2"], "targets.capture.h5: frame 2 is outside the capture's 2 frames"),
                       (["-o", str(tmp_path / "p.jpg")], "p.jpg: unknown picture extension '.jpg'")):
        assert main(["plot", str(target_capture), *argv]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and text in err, err
    assert not (tmp_path / "p.jpg").exists()
    with pytest.raises(SystemExit) as e:
        main(["plot", str(target_capture), "--kind", "polar"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "argument --kind: invalid choice: 'polar'" in err
