"""DCA1000 reader against the real IWR6843ISK capture (README + expected_parse.json beside the data)."""

import hashlib
import json

import numpy as np
import pytest
from scipy.signal import argrelmax

from hardware.dca1000 import LAYOUTS, AdcFormat, AdcRecording, decode_frames, encode_frames, read_adc
from hardware.ticfg import read_mmwave_json
from millipcd.radar import IWR6843ISK
from millipcd.rangefft import range_spectrum


@pytest.fixture(scope="module")
def real(dca_dir):
    expected = json.loads((dca_dir / "expected_parse.json").read_text())
    setup = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json")
    return dca_dir / "adc_data.bin", setup, expected


def range_profile(adc, remove_dc=False):
    """Mean power over all chirps and channels of a Hann-windowed range FFT: float [sample]."""
    spec = range_spectrum(adc.reshape(-1, adc.shape[-1]), "hann", remove_dc=remove_dc)
    return (np.abs(spec) ** 2).mean(axis=0)


def top_maxima(p, k):
    m = argrelmax(p)[0]
    return m[np.argsort(p[m])[::-1]][:k].tolist()


def test_real_capture_shape_and_first_samples(real):
    path, setup, exp = real
    assert hashlib.sha256(path.read_bytes()).hexdigest() == exp["sha256"]
    rec = read_adc(path, setup.radar, setup.adc_format)
    assert isinstance(rec.raw(), np.memmap) and rec.dropped_bytes == 0
    d = rec.read()
    assert d.dtype == np.complex64
    assert list(d.shape) == exp["shape_frames_loops_tx_rx_samples"]
    assert rec.raw()[0, :8].tolist() == exp["first_int16"]
    for key in ("d[0,0,0,0,0:4]", "d[0,0,0,1,0:2]", "d[0,0,1,0,0:2]", "d[0,84,2,3,510:512]"):
        idx = tuple(slice(*map(int, s.split(":"))) if ":" in s else int(s) for s in key[2:-1].split(","))
        np.testing.assert_array_equal(d[idx], [complex(v.replace(" ", "")) for v in exp[key]], err_msg=key)
    np.testing.assert_array_equal(rec[0], d[0])


def test_real_capture_range_peaks(real):
    path, setup, exp = real
    d = read_adc(path, setup.radar, setup.adc_format).read()
    p = range_profile(d)
    assert top_maxima(p, 3) == [40, 27, 3]
    assert top_maxima(p, 6) == exp["range_profile_local_maxima_bins_hann_mean_power"]
    metres = np.array(top_maxima(p, 3)) * setup.radar.range_bin
    np.testing.assert_allclose(metres, exp["range_profile_local_maxima_m"][:3], atol=0.005)
    assert setup.radar.range_bin == pytest.approx(exp["range_bin_m"], abs=1e-5)
    assert p.max() / np.median(p) > 4000  # README: 4284
    p_dc = range_profile(d, remove_dc=True)
    assert p_dc[1:256].sum() / p_dc[257:].sum() == pytest.approx(exp["energy_ratio_bins_1_255_over_257_511"], rel=0.01)
    # static scene: bin 40 peaks at zero Doppler (FFT over loops)
    doppler = np.abs(np.fft.fft(np.fft.fft(d[0] * np.hanning(512), axis=-1)[..., 40], axis=0)) ** 2
    assert int(np.argmax(doppler.mean(axis=(1, 2)))) == 0


def test_wrong_layouts_give_documented_artefacts(real):
    path, setup, _ = real
    swapped = read_adc(path, setup.radar, "qqii").read()
    p = range_profile(swapped)
    assert top_maxima(p, 3) == [472, 485, 509]  # mirrored: 512 - (40, 27, 3)
    assert p[1:256].sum() / p[257:].sum() < 0.1
    p = range_profile(read_adc(path, setup.radar, "iqiq").read())
    assert 300 < p.max() / np.median(p) < 1000  # smeared (README: 600 instead of 4284)
    interleaved = read_adc(path, setup.radar, AdcFormat("iiqq", rx_interleaved=True)).read()
    p = range_profile(interleaved)
    assert p.max() / np.median(p) < 10  # noise (README: 4.5)


def test_partial_trailing_frame_is_reported_and_dropped(real, tmp_path):
    path, setup, _ = real
    data = path.read_bytes()
    f = tmp_path / "adc_data.bin"
    f.write_bytes(data + data + data[:1001])  # 2 frames + a partial one (odd byte count too)
    with pytest.warns(UserWarning, match="partial frame of 1001 bytes"):
        rec = AdcRecording(f, setup.radar, setup.adc_format)
    assert rec.num_frames == 2 and rec.dropped_bytes == 1001 and rec.shape == (2, 85, 3, 4, 512)
    np.testing.assert_array_equal(rec[1], rec[0])
    np.testing.assert_array_equal(rec[-1], read_adc(path, setup.radar).read()[0])
    with pytest.raises(IndexError):
        rec[2]
    small = tmp_path / "small.bin"
    small.write_bytes(data[:5000])
    with pytest.raises(ValueError, match="small.bin: 5000 bytes is less than one frame"):
        AdcRecording(small, setup.radar)
    with pytest.raises(FileNotFoundError, match="nope.bin"):
        AdcRecording(tmp_path / "nope.bin", setup.radar)


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("interleaved", [False, True])
def test_encode_decode_round_trip(layout, interleaved):
    radar = IWR6843ISK.replace(num_loops=2, num_samples=16, tx_order=(0, 2))
    rng = np.random.default_rng(3)
    shape = (3,) + radar.frame_shape
    adc = rng.integers(-32768, 32768, shape) + 1j * rng.integers(-32768, 32768, shape)
    if layout == "real":
        adc = adc.real + 0j
    fmt = AdcFormat(layout, interleaved)
    raw = np.frombuffer(encode_frames(adc, fmt), dtype="<i2").reshape(3, -1)
    np.testing.assert_array_equal(decode_frames(raw, radar, fmt), adc.astype(np.complex64))
    assert raw.min() < 0  # signed int16, not uint16


def test_layout_name_checked():
    with pytest.raises(ValueError, match="unknown ADC layout 'iqqi'"):
        AdcFormat("iqqi")
