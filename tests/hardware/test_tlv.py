"""UART TLV parser: the real recording with byte loss, synthetic damage, and fuzzing."""

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hardware.tlv import (MAGIC, TlvParser, container_to_stream, encode_packet, parse_stream,
                          read_debug_container, ti_to_radar_frame)

RECORDING = "raw_radar_data_20250808_162518.bin"
# bytes a mutation inserts: random, or random around a magic word (a fake packet start)
INSERTS = st.binary(max_size=48) | st.builds(lambda a, b: a + MAGIC + b, st.binary(max_size=8), st.binary(max_size=40))


def make_frames(n, seed=0):
    """n packets with known content: (bytes, [points_ti float32 [N, 4]])."""
    rng = np.random.default_rng(seed)
    packets, truth = [], []
    for k in range(n):
        pts = rng.uniform(-5, 5, (int(rng.integers(0, 12)), 4)).astype(np.float32)
        side = rng.integers(0, 300, (len(pts), 2))
        packets.append(encode_packet(k + 1, pts, range_profile=rng.integers(0, 60000, 64), stats=range(6),
                                     side_info=side, extra_tlvs=[(9, b"\x01" * 12)] if k % 2 else ()))
        truth.append(pts)
    return packets, truth


def test_real_recording_with_byte_loss(uart_dir):
    expected = json.loads((uart_dir / "expected_parse.json").read_text())
    meta, records = read_debug_container(uart_dir / RECORDING)
    assert meta["baudrate"] == 921600 and bytes.fromhex(meta["magic_word"]) == MAGIC
    assert len(records) == expected["n_records"]
    stream = container_to_stream(records)
    frames, summary = parse_stream(stream)
    by_number = {f.frame_number: f for f in frames}
    for rec in expected["records"]:
        f = by_number[rec["header"]["frame_number"]]
        assert f.header == rec["header"]
        # byte loss shifted some floats into garbage: those points are dropped and counted
        assert len(f.points) + f.dropped_points == rec["header"]["num_detected_obj"] == rec["first_tlv"][1] // 16
        assert np.all(np.linalg.norm(f.points[:, :3], axis=1) < 100) and np.all(np.abs(f.points[:, 3]) < 100)
        # TI (x right, y forward) -> ours (x forward, y left)
        x_ti, y_ti, z_ti, v = rec["first_point_xyzv"]
        np.testing.assert_allclose(f.points[0], [y_ti, -x_ti, z_ti, v], atol=1e-5)
        # the packet is cut at the next frame's magic word, found inside its payload
        assert f.damaged and f"cut after {40 + rec['embedded_magic_offset_in_payload']} by the next magic" in f.problems[0]
        assert any("overruns the packet" in p for p in f.problems)  # garbage TLV header after the loss
    # the next (even) frame's header sits inside each payload: reported, damaged, without points
    even = [f for f in frames if f.frame_number % 2 == 0]
    assert [f.frame_number for f in even] == list(range(2, 57, 2))
    assert all(f.damaged and len(f.points) == 0 for f in even)
    detected = sum(r["header"]["num_detected_obj"] for r in expected["records"])
    assert summary["points"] + summary["dropped_points"] == detected == 790
    assert summary == {"frames": 56, "points": summary["points"], "damaged": 56, "skipped_bytes": 0,
                       "dropped_points": summary["dropped_points"]}
    assert parse_stream(stream, chunk=97)[1] == summary  # the same when fed in small reads


def test_clean_stream_round_trip():
    packets, truth = make_frames(6)
    frames, summary = parse_stream(b"".join(packets), chunk=5)
    assert summary == {"frames": 6, "points": sum(map(len, truth)), "damaged": 0, "skipped_bytes": 0,
                       "dropped_points": 0}
    for f, pts in zip(frames, truth):
        assert not f.damaged
        np.testing.assert_array_equal(f.points[:, :3], ti_to_radar_frame(pts[:, :3]))
        np.testing.assert_array_equal(f.points[:, 3], pts[:, 3])
        assert f.stats["inter_frame_cpu_load"] == 5 and len(f.range_profile) == 64 and len(f.snr_db) == len(pts)
    assert frames[1].unknown_tlvs == [9] and frames[0].unknown_tlvs == []


def test_frame_axes():
    # a target straight ahead of the board (TI y) is on our +x axis; one to the right (TI +x) on our -y
    np.testing.assert_array_equal(ti_to_radar_frame([[0, 2, 0], [1, 0, 0.5]]), [[2, 0, 0], [0, -1, 0.5]])


def test_damage_is_contained():
    packets, truth = make_frames(5)
    p = list(packets)
    p[1] = p[1][:60]                                          # lost bytes: cut by the next magic
    p[2] = p[2][:44] + (10 ** 9).to_bytes(4, "little") + p[2][48:]   # absurd TLV length
    p[3] = p[3][:12] + (2 ** 31).to_bytes(4, "little") + p[3][16:]   # absurd packet length
    stream = b"noise" + p[0] + b"\xff" * 13 + p[1] + p[2] + p[3] + p[4][:-40]          # end cut short
    frames, summary = parse_stream(stream)
    numbers = [f.frame_number for f in frames]
    assert numbers == [1, 2, 3, 5]                           # 4's header is rejected, its bytes skipped
    assert [f.damaged for f in frames] == [False, True, True, True]
    np.testing.assert_array_equal(frames[0].points[:, 3], truth[0][:, 3])
    assert "overruns" in frames[2].problems[0]
    assert "end of the stream" in frames[3].problems[0]
    assert summary["skipped_bytes"] == 5 + 13 + len(p[3])
    assert summary["damaged"] == 3


def test_magic_inside_payload_resyncs():
    packets, _ = make_frames(3)
    evil = encode_packet(7, extra_tlvs=[(42, b"ab" + MAGIC + b"cd" * 20)])
    frames, summary = parse_stream(packets[0] + evil + packets[1])
    assert [f.frame_number for f in frames] == [1, 7, 2] and frames[1].damaged and not frames[2].damaged
    # cut at the fake magic (40 + 8 + 8 + 2 bytes in); its "header" is garbage, so the rest is skipped
    assert summary["skipped_bytes"] == len(evil) - 58


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=3000), st.integers(1, 400))
def test_fuzz_random_bytes(data, chunk):
    frames, summary = parse_stream(MAGIC + data, chunk=chunk)
    assert summary["frames"] == len(frames) <= (MAGIC + data).count(MAGIC)
    assert summary["skipped_bytes"] <= len(data) + len(MAGIC)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 10 ** 6), st.integers(0, 80), INSERTS), max_size=6),
       st.integers(1, 500))
def test_fuzz_mutated_stream_keeps_untouched_frames(mutations, chunk):
    packets, _ = make_frames(8, seed=1)
    stream = bytearray(b"".join(packets))
    starts = np.cumsum([0] + [len(p) for p in packets])
    edits = sorted((pos % (len(stream) + 1), n_delete, insert) for pos, n_delete, insert in mutations)
    touched = set()
    for i in reversed(range(len(edits))):  # from the back, not overlapping: original offsets stay valid
        pos, n_delete, insert = edits[i]
        n_delete = min(n_delete, (edits[i + 1][0] if i + 1 < len(edits) else len(stream)) - pos)
        stream[pos:pos + n_delete] = insert
        touched |= {k for k in range(len(packets)) if pos < starts[k + 1] and pos + max(n_delete, 1) > starts[k]}
    frames, summary = parse_stream(bytes(stream), chunk=chunk)
    intact = {f.frame_number: f for f in frames if not f.damaged}
    for k in set(range(len(packets))) - touched:
        clean = parse_stream(packets[k])[0][0]
        assert k + 1 in intact, f"untouched frame {k + 1} lost"
        np.testing.assert_array_equal(intact[k + 1].points, clean.points)
    assert summary["damaged"] == sum(f.damaged for f in frames)


def test_parser_never_waits_forever_on_absurd_length():
    p = TlvParser(max_packet_len=4096)
    packets, _ = make_frames(2)
    bad = packets[0][:12] + (4000).to_bytes(4, "little") + packets[0][16:]  # says 4000 bytes, has ~300
    out = p.feed(bytes(bad)) + p.feed(packets[1])
    assert [f.frame_number for f in out] == [1, 2] and out[0].damaged and not out[1].damaged
