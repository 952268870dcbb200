import numpy as np
import pytest

from millipcd.radar import C, IWR6843ISK, RadarConfig


def test_iwr6843isk_preset_matches_design():
    r = IWR6843ISK
    assert (r.num_tx, r.num_rx, r.num_virtual) == (3, 4, 12)
    assert r.start_frequency == 60e9
    assert r.ramp_bandwidth == pytest.approx(4e9)
    # virtual array tx+rx in half-wavelengths (far field): TX1 -> az 0..3, TX2 -> az 2..5 el 1, TX3 -> az 4..7
    half = C / 62e9 / 2
    far = (r.tx_positions[list(r.tx_order)][:, None] + r.rx_positions[None]).reshape(-1, 3) / half
    az, el = -far[:, 1], far[:, 2]
    np.testing.assert_allclose(az, [0, 1, 2, 3, 2, 3, 4, 5, 4, 5, 6, 7], atol=1e-9)
    np.testing.assert_allclose(el, [0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(r.virtual_positions, far * half / 2)


def test_preset_known_figures():
    """The IWR6843ISK preset's figures, worked out by hand: 100 MHz/us slope, 256 samples at 7.2 Msps ->
    35.56 us sampled, 3.556 GHz sampled bandwidth; c / 2B = 4.216 cm range resolution; complex sampling's
    maximum beat frequency fs = 7.2 MHz -> c fs / 2S = 10.79 m maximum range."""
    r = IWR6843ISK
    assert (r.slope, r.sample_rate, r.num_samples) == (100e12, 7.2e6, 256)
    assert r.bandwidth == pytest.approx(3.5556e9, rel=1e-4)
    assert r.range_resolution == pytest.approx(0.04216, rel=1e-4)
    assert r.max_range == pytest.approx(10.793, rel=1e-4)
    assert r.beat_frequency(2.0) == pytest.approx(1.3343e6, rel=1e-4)       # 2 * 2 m * 1e14 / c


def test_a_ti_profile_has_tis_documented_resolution_and_range():
    """TI's worked example (S. Rao, "Introduction to mmWave sensing: FMCW radars"): a chirp sampled over 4 GHz
    resolves c / 2B = 3.75 cm; complex sampling at fs sees beat frequencies up to fs, so the maximum range is
    fs c / 2S: 6.4 Msps at 100 MHz/us -> 9.59 m. The sampled sweep's centre frequency is
    60 GHz + S (t_adc + (N - 1) / 2fs) = 62.29 GHz, midway between the first and last sample
    (wavelength 4.813 mm)."""
    r = IWR6843ISK.replace(sample_rate=6.4e6, ramp_end_time=45e-6)     # 256 samples: 40 us of a 100 MHz/us ramp
    assert r.bandwidth == pytest.approx(4e9)
    assert r.range_resolution == pytest.approx(0.03747, rel=1e-3)
    assert r.max_range == pytest.approx(9.593, rel=1e-3)
    assert r.center_frequency == pytest.approx(62.2922e9, rel=1e-6)
    assert r.wavelength == pytest.approx(4.8127e-3, rel=1e-4)
    assert r.frame_shape == (16, 3, 4, 256)


@pytest.mark.parametrize("distance", [1.0, 2.5, 6.0])
def test_a_point_targets_beat_tone_is_where_the_radar_says(distance):
    """The IF of a reflector at a known distance (synthesised from its delay, not from the formulas under
    test) peaks at the beat frequency and range bin the config derives."""
    from millipcd.imaging.range import range_fft
    from millipcd.testing.synthetic import point_target_adc

    r = IWR6843ISK.replace(num_loops=1)
    adc = point_target_adc(r, [[distance, 0.0, 0.0]], np.eye(4))[0, 0, 0, 0]      # TX1 -> RX1 [sample]
    spectrum = np.abs(np.fft.fft(adc * np.hanning(len(adc)), 64 * len(adc)))
    f_peak = np.argmax(spectrum) * r.sample_rate / len(spectrum)
    assert f_peak == pytest.approx(r.beat_frequency(distance), abs=0.01 * r.sample_rate / r.num_samples)
    profile, ranges = range_fft(adc, r)
    assert abs(ranges[np.argmax(np.abs(profile))] - distance) <= r.range_bin / 2 + 1e-3   # antenna offsets: mm


def test_json_round_trip():
    cfg = RadarConfig.from_json(IWR6843ISK.to_json())
    assert cfg == IWR6843ISK
    np.testing.assert_array_equal(cfg.tx_positions, IWR6843ISK.tx_positions)
    assert cfg.replace(num_loops=4).num_loops == 4


@pytest.mark.parametrize("change, message", [
    ({"slope": -1.0}, "slope"),
    ({"num_samples": 1024}, "ends after the ramp"),
    ({"tx_order": (0, 5)}, "tx_order"),
    ({"frame_period": 1e-4}, "do not fit"),
])
def test_invalid_configs_are_rejected(change, message):
    with pytest.raises(ValueError, match=message):
        IWR6843ISK.replace(**change)


def test_unknown_json_field_is_rejected():
    d = IWR6843ISK.to_dict()
    d["bogus"] = 1
    with pytest.raises(ValueError, match="bogus"):
        RadarConfig.from_dict(d)


def test_spherical_gives_range_azimuth_and_elevation_in_degrees():
    from millipcd.radar import spherical

    r, az, el = spherical(np.array([[1.0, 1.0, 0.0], [0.0, -2.0, 0.0], [1.0, 0.0, 1.0]]))
    assert np.allclose(r, [np.sqrt(2), 2.0, np.sqrt(2)])
    assert np.allclose(az, [45.0, -90.0, 0.0]) and np.allclose(el, [0.0, 0.0, 45.0])
