"""Seeded, bounded fuzzing of the UART dump loader/parser and the DCA1000 reader: damaged input gives
either a result or a one-line ValueError naming the file, never another exception."""

import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from hardware.dca1000 import AdcRecording, encode_frames, find_misalignment
from hardware.tlv import TlvParser, encode_packet, load_dump, parse_stream, read_debug_container
from millipcd.radar import IWR6843ISK

RECORDING = "raw_radar_data_20250808_162518.bin"


def mutate(data: bytes, rng) -> bytes:
    """1-5 bit flips, deletions (1-3 bytes) and insertions (1-3 random bytes) at random places."""
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 6))):
        kind, pos = int(rng.integers(0, 3)), int(rng.integers(0, len(b)))
        if kind == 0:
            b[pos] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1:
            del b[pos:pos + int(rng.integers(1, 4))]
        else:
            b[pos:pos] = rng.integers(0, 256, int(rng.integers(1, 4)), dtype=np.uint8).tobytes()
    return bytes(b)


def test_fuzz_load_dump_and_parse(uart_dir, tmp_path):
    src = (uart_dir / RECORDING).read_bytes()
    rng = np.random.default_rng(19)
    path = tmp_path / "fuzz.bin"
    rejected = 0
    for _ in range(300):
        path.write_bytes(mutate(src, rng))
        try:
            data, _ = load_dump(path, [])
        except ValueError as e:   # only a damaged first line (metadata) rejects the whole container
            assert str(path) in str(e) and "\n" not in str(e)
            rejected += 1
            continue
        frames, summary = parse_stream(data)
        assert summary["frames"] == len(frames)
        for f in frames:   # nothing absurd is passed on as a detection
            assert np.all(np.linalg.norm(f.points[:, :3].astype(np.float64), axis=1) <= 100)
    assert rejected < 15


def test_cut_short_container_keeps_its_complete_records(uart_dir, tmp_path):
    src = (uart_dir / RECORDING).read_bytes()
    _, records = read_debug_container(uart_dir / RECORDING)
    cut = src.rindex(b"FRAME_START") + 200   # inside the last record
    (tmp_path / "cut.bin").write_bytes(src[:cut])
    notes = []
    _, kept = read_debug_container(tmp_path / "cut.bin", notes)
    assert kept == records[:-1]
    assert len(notes) == 1 and "cut short by the end of the file" in notes[0] and f"record {len(records)}" in notes[0]


def test_bad_record_is_dropped_and_the_rest_kept(uart_dir, tmp_path):
    src = (uart_dir / RECORDING).read_bytes()
    _, records = read_debug_container(uart_dir / RECORDING)
    i = src.index(b"'num_tlvs'")   # first record's header loses a key
    (tmp_path / "bad.bin").write_bytes(src[:i] + b"'num_tlvz'" + src[i + 10:])
    notes = []
    _, kept = read_debug_container(tmp_path / "bad.bin", notes)
    assert kept == records[1:] and "lacks 'num_tlvs'" in notes[0]


def test_implausible_points_dropped_and_counted():
    good = [[0.5, 2.0, 0.1, -0.3], [1.0, 1.0, 0.0, 0.0]]
    bad = [[0.0, -5.4e8, 0.0, 0.0], [0.1, 1.0, 0.0, 1e23], [1e-38, 1.0, 0.0, 0.0]]
    side = [[150, 300]] * 5
    stream = encode_packet(7, good + bad, side_info=side) + encode_packet(8, good)
    frames, summary = parse_stream(stream)
    assert summary == {"frames": 2, "points": 4, "damaged": 1, "skipped_bytes": 0, "dropped_points": 3}
    f = frames[0]
    assert f.dropped_points == 3 and len(f.points) == len(f.snr_db) == 2
    assert "3 of 5 points implausible" in f.problems[0]
    # a radar's own limits: 2.1 m is beyond a profile with less unambiguous range
    p = TlvParser(radar=SimpleNamespace(max_range=2.05, max_velocity=5.0))
    out = p.feed(encode_packet(1, good)) + p.close()
    assert len(out[0].points) == 1 and p.dropped_points == 1


@pytest.fixture(scope="module")
def small_adc(tmp_path_factory):
    radar = IWR6843ISK.replace(num_loops=2, num_samples=64)
    rng = np.random.default_rng(0)
    n = np.arange(64)
    tone = 800 * np.exp(2j * np.pi * 9 * n / 64)   # a reflector at bin 9 plus noise: samples well inside int16
    adc = tone + rng.normal(0, 40, (4,) + radar.frame_shape) + 1j * rng.normal(0, 40, (4,) + radar.frame_shape)
    return radar, encode_frames(np.round(adc))


def test_fuzz_dca1000_reader(small_adc, tmp_path):
    radar, data = small_adc
    rng = np.random.default_rng(5)
    path = tmp_path / "adc.bin"
    for _ in range(100):
        path.write_bytes(mutate(data, rng)[: int(rng.integers(len(data) // 2, len(data) + 4))])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                rec = AdcRecording(path, radar)
            except ValueError as e:
                assert str(path) in str(e)
                continue
        assert rec.read().shape == (rec.num_frames,) + radar.frame_shape


def test_one_byte_slip_is_found_with_its_offset(small_adc, tmp_path):
    radar, data = small_adc
    assert find_misalignment(data) is None
    frame = len(data) // 4
    for cut in (frame + 1001, 3 * frame - 7):
        for damaged in (data[:cut] + data[cut + 1:], data[:cut] + b"\x00" + data[cut:]):
            path = tmp_path / "slip.bin"
            path.write_bytes(damaged)
            with pytest.warns(UserWarning, match=f"slips by one byte near byte .*frame ({cut // frame - 1}|{cut // frame})"
                              f"[)]: a byte was lost or inserted there, so frames from"):
                rec = AdcRecording(path, radar)
            assert cut - 2 * 512 <= rec.misaligned_at <= cut + 512


def test_real_frame_with_a_byte_lost(dca_dir, tmp_path):
    src = (dca_dir / "adc_data.bin").read_bytes()
    three = src * 3
    cut = len(src) + 123_457
    assert find_misalignment(three) is None
    at = find_misalignment(three[:cut] + three[cut + 1:])
    assert cut - 2 * 512 <= at <= cut + 512
