"""TI .cfg and mmWave Studio JSON -> RadarConfig; cfg round trip; one-line errors naming the line."""

import json

import numpy as np
import pytest

from hardware.ticfg import TiCfg, load_setup, radar_to_cfg, read_mmwave_json
from millipcd.radar import IWR6843ISK


def test_real_user_profile_cfg(uart_dir):
    path = uart_dir / "user_profile_at_commit.cfg"
    cfg = TiCfg.read(path)
    s = cfg.setup()
    r = s.radar
    # profileCfg 0 60 7 3 24 0 0 166 1 256 12500 0 0 158; frameCfg 0 1 32 0 125.00 1 0; channelCfg 15 5 0
    assert (r.start_frequency, r.slope, r.sample_rate) == (60e9, 166e12, 12.5e6)
    assert (r.num_samples, r.num_loops, r.frame_period) == (256, 32, 0.125)
    assert (r.idle_time, r.adc_start_time, r.ramp_end_time) == (7e-6, 3e-6, 24e-6)
    assert r.tx_order == (0, 2) and r.num_rx == 4 and r.frame_shape == (32, 2, 4, 256)
    assert (r.hpf1_corner, r.hpf2_corner) == (175e3, 350e3)     # hpfCornerFreq1, hpfCornerFreq2 = 0 0
    np.testing.assert_allclose(r.virtual_positions[4:], (IWR6843ISK.tx_positions[2] + IWR6843ISK.rx_positions) / 2)
    assert s.adc_format.layout == "qqii"  # adcbufCfg -1 0 1 1 1: SampleSwap = 1
    assert s.num_frames == 0
    # written back exactly as read, unknown/odd commands (multiObjBeamForming -1 False 0.5) verbatim
    assert cfg.text() == path.read_text().rstrip("\n") + "\n"
    again = TiCfg.parse(cfg.text())
    assert [c.text() for c in again.commands] == [c.text() for c in cfg.commands]
    assert again.setup().radar == r
    assert "sensorStart" not in cfg.lines_to_send() and cfg.lines_to_send()[0] == "sensorStop"


@pytest.mark.parametrize("radar", [IWR6843ISK, IWR6843ISK.replace(tx_order=(2, 0), num_loops=64, frame_period=0.1)])
def test_radar_to_cfg_round_trip(radar, tmp_path):
    cfg = radar_to_cfg(radar, num_frames=7)
    cfg.write(tmp_path / "x.cfg")
    s = load_setup(tmp_path / "x.cfg")
    assert s.radar == radar and s.num_frames == 7 and s.adc_format.layout == "qqii"


def test_rx_subset_from_mask():
    text = radar_to_cfg(IWR6843ISK).text().replace("channelCfg 15 7 0", "channelCfg 5 7 0")
    r = TiCfg.parse(text).setup().radar
    np.testing.assert_array_equal(r.rx_positions, IWR6843ISK.rx_positions[[0, 2]])
    assert TiCfg.parse(radar_to_cfg(r).text()).setup().radar == r


def _edit(old, new):
    text = radar_to_cfg(IWR6843ISK).text()
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize("old,new,message", [
    ("frameCfg 0 2 16 0 20 1 0", "frameCfg 0 2 16 0 20 1", r"<cfg>:\d+: frameCfg takes 7 arguments, got 6"),
    ("adcCfg 2 1", "adcCfg 2 1 0", r"<cfg>:\d+: adcCfg takes 2 arguments, got 3"),
    ("chirpCfg 1 1 0 0 0 0 0 2", "chirpCfg 1 1 0 0 0 0 0 3", r":\d+: txEnable 3 must enable exactly one TX"),
    ("channelCfg 15 7 0", "channelCfg 15 5 0", r":\d+: txEnable 2 uses a TX not enabled"),
    ("channelCfg 15 7 0", "channelCfg 0 7 0", r":\d+: channelCfg rxChannelEn = 0 is out of range"),
    ("profileCfg 0 60 ", "profileCfg 0 77 ", r":\d+: profileCfg startFreq = 77.0 is out of range"),
    (" 256 7200 ", " 512 7200 ", r":9: invalid RadarConfig: sampling .* ends after the ramp"),
    (" 100 1 256 ", " 120 1 256 ", r":\d+: the ramp ends at 64.800 GHz"),
    (" 256 7200 ", " 25x6 7200 ", r":\d+: profileCfg numAdcSamples must be a number, got '25x6'"),
    ("chirpCfg 2 2 0", "chirpCfg 2 2 1", r":\d+: chirpCfg uses profile 1, which no profileCfg defines"),
    ("frameCfg 0 2 ", "frameCfg 0 3 ", r":\d+: frameCfg uses chirp 3, which no chirpCfg defines"),
    ("frameCfg 0 2 16 0 20 ", "frameCfg 0 2 16 0 0.5 ", r"do not fit in the frame period"),
    ("dfeDataOutputMode 1", "dfeDataOutputMode 3", r":4: only dfeDataOutputMode 1"),
    (" 7200 0 0 30", " 7200 4 0 30", r":\d+: profileCfg hpfCornerFreq1 = 4 is out of range \[0, 3\]"),
    (" 7200 0 0 30", " 7200 0 x 30", r":\d+: profileCfg hpfCornerFreq2 must be a number, got 'x'"),
])
def test_bad_cfg_is_one_line_error_with_line_number(old, new, message):
    with pytest.raises(ValueError, match=message) as e:
        TiCfg.parse(_edit(old, new)).setup()
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("codes, corners", [((0, 0), (175e3, 350e3)), ((1, 1), (235e3, 700e3)),
                                            ((2, 2), (350e3, 1.4e6)), ((3, 3), (700e3, 2.8e6)),
                                            ((2, 3), (350e3, 2.8e6))])
def test_hpf_corners_from_profile_cfg(codes, corners, tmp_path):
    # profileCfg's hpfCornerFreq1 / hpfCornerFreq2 codes (mmwavelink rlProfileCfg_t): the corners in Hz, and
    # written back as the same codes
    r = TiCfg.parse(_edit(" 7200 0 0 30", f" 7200 {codes[0]} {codes[1]} 30")).setup().radar
    assert (r.hpf1_corner, r.hpf2_corner) == corners
    assert f" 7200 {codes[0]} {codes[1]} 30" in radar_to_cfg(r).text()
    assert TiCfg.parse(radar_to_cfg(r).text()).setup().radar == r


def test_hpf_corners_of_the_grid_recording_and_errors():
    from hardware.grid import GRID_DEFAULTS

    r = load_setup(GRID_DEFAULTS["config"]).radar       # profileCfg 0 60 7 6 133 0 0 29.982 1 256 2047 0 0 30
    assert (r.hpf1_corner, r.hpf2_corner) == (175e3, 350e3) and r.slope == 29.982e12
    with pytest.raises(ValueError, match=r"radar_to_cfg: hpf1_corner = 200 kHz is not one of TI's corners"):
        radar_to_cfg(IWR6843ISK.replace(hpf1_corner=200e3))
    with pytest.raises(ValueError, match=r"hpf2_corner must be > 0"):
        IWR6843ISK.replace(hpf2_corner=0.0)


def test_line_number_is_right(tmp_path):
    p = tmp_path / "bad.cfg"
    p.write_text("% comment\nsensorStop\n\nprofileCfg 0 60 7\n")
    with pytest.raises(ValueError, match=r"bad.cfg:4: profileCfg takes 14 arguments, got 3"):
        TiCfg.read(p)
    with pytest.raises(FileNotFoundError, match="missing.cfg"):
        TiCfg.read(tmp_path / "missing.cfg")
    with pytest.raises(ValueError, match="no frameCfg command"):
        TiCfg.parse(_edit("frameCfg", "% frameCfg")).setup()


def test_mmwave_studio_json(dca_dir):
    s = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json")
    r = s.radar
    assert r.start_frequency == pytest.approx(60e9, abs=10)
    assert r.slope == pytest.approx(29.837e12, rel=1e-6)
    assert (r.sample_rate, r.num_samples, r.num_loops, r.tx_order) == (4e6, 512, 85, (0, 1, 2))
    assert (r.idle_time, r.adc_start_time, r.ramp_end_time, r.frame_period) == (280e-6, 6e-6, 134e-6, 0.15)
    assert r.num_rx == 4 and s.num_frames == 100 and s.adc_format.layout == "iiqq"
    assert r.range_bin == pytest.approx(0.03925, abs=1e-5)
    assert (r.hpf1_corner, r.hpf2_corner) == (175e3, 350e3)     # "hpfCornerFreq1": 0, "hpfCornerFreq2": 0
    assert load_setup(dca_dir / "mmwaveDevice.mmwave.json").radar == r


def test_load_setup_radarconfig_json_and_errors(tmp_path):
    p = tmp_path / "radar.json"
    p.write_text(IWR6843ISK.to_json())
    assert load_setup(p).radar == IWR6843ISK
    p.write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="radar.json: neither a mmWave Studio config nor a RadarConfig"):
        load_setup(p)
    p.write_text("{not json")
    with pytest.raises(ValueError, match="radar.json: not JSON"):
        load_setup(p)
