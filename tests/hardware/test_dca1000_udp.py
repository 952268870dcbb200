"""Live DCA1000 UDP capture on loopback (127.0.0.1 only): the real capture replayed with drops,
reordering and duplicates injected, then read back with the file reader. Senders pace themselves on
what the recorder took (millipcd.testing.fake_dca1000), never on the clock."""

import threading

import numpy as np
import pytest

from hardware.dca1000 import AdcRecording
from hardware.dca1000_udp import CMD, MAX_DATA, Dca1000Control, UdpRecorder, pack_packet
from hardware.ticfg import read_mmwave_json
from millipcd.testing.fake_dca1000 import STALL_S, FakeFpga, send_paced


def start(rec):
    """``rec.run`` in a thread until ``rec.stop()``; returns (thread, dict that gets the report)."""
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("report", rec.run(idle_timeout=None)))
    t.start()
    return t, out


def test_replay_with_loss_and_reordering(dca_dir, tmp_path):
    data = (dca_dir / "adc_data.bin").read_bytes()
    data = data + data  # 2 frames: 4177920 bytes, not a multiple of 1456
    chunks = [data[a:a + MAX_DATA] for a in range(0, len(data), MAX_DATA)]
    packets = [pack_packet(k + 1, k * MAX_DATA, c) for k, c in enumerate(chunks)]
    n = len(packets)
    dropped = {1, 7, 500, 501, 502, n // 2, n - 3}                # includes the first packet
    order = [k for k in range(n) if k + 1 not in dropped]
    for i in range(10, len(order) - 1, 97):                       # swap neighbours: reordering
        order[i], order[i + 1] = order[i + 1], order[i]
    stream = [packets[k] for k in order] + [packets[100], packets[2000], b"short"]  # 2 duplicates, 1 runt

    rec = UdpRecorder(tmp_path / "adc_data.bin", host="127.0.0.1", port=0)
    t, out = start(rec)
    try:
        send_paced(rec.port, stream, rec)      # returns once the recorder has taken every datagram
    finally:
        rec.stop()
        t.join()
    r = out["report"]
    assert r.lost_sequence_numbers == sorted(dropped) and r.packets_lost == len(dropped)
    assert r.packets_received == n - len(dropped) and r.duplicates == 2 and r.malformed == 1
    assert r.out_of_order >= len(range(10, len(order) - 1, 97))
    assert r.bytes_in_file == len(data)
    assert r.zero_filled_bytes == sum(len(chunks[s - 1]) for s in dropped)
    assert (tmp_path / "adc_data.bin.loss.json").is_file()

    got = (tmp_path / "adc_data.bin").read_bytes()
    want = bytearray(data)
    for s in dropped:
        want[(s - 1) * MAX_DATA:(s - 1) * MAX_DATA + len(chunks[s - 1])] = bytes(len(chunks[s - 1]))
    assert got == bytes(want)
    # and the file reads as 2 frames whose range profile still peaks at bin 40
    setup = read_mmwave_json(dca_dir / "mmwaveDevice.mmwave.json")
    adc = AdcRecording(tmp_path / "adc_data.bin", setup.radar, setup.adc_format).read()
    assert adc.shape[0] == 2
    power = (np.abs(np.fft.fft(adc[1] * np.hanning(512), axis=-1)) ** 2).reshape(-1, 512).mean(0)
    assert int(np.argmax(power[1:256])) + 1 == 40


def test_bind_error_names_address():
    with pytest.raises(OSError, match="cannot listen on 192.0.2.1:4098"):
        UdpRecorder("x.bin", host="192.0.2.1", port=4098)  # TEST-NET address: never local


def test_control_port_drives_a_live_capture(dca_dir, tmp_path):
    data = (dca_dir / "adc_data.bin").read_bytes()
    rec = UdpRecorder(tmp_path / "live.bin", host="127.0.0.1", port=0)
    t, out = start(rec)
    fpga = FakeFpga(rec, data)
    try:
        with Dca1000Control(host="127.0.0.1", board=fpga.addr, port=0, timeout=STALL_S) as ctl:
            ctl.connect()
            ctl.configure(lanes=2)
            ctl.start()                        # the fake's reply comes after the whole stream was taken
            ctl.stop()
    finally:
        fpga.close()
        rec.stop()
        t.join()
    codes = [c for c, _ in fpga.commands]
    assert codes == [CMD["system_connect"], CMD["config_fpga"], CMD["config_packet"], CMD["record_start"],
                     CMD["record_stop"]]
    assert fpga.commands[1][1] == bytes.fromhex("01020102031e")   # raw, 2 lanes, LVDS, Ethernet, 16 bit
    assert fpga.commands[2][1] == bytes.fromhex("c005350c0000")   # 1472-byte packets, 25 us apart
    assert out["report"].packets_lost == 0 and (tmp_path / "live.bin").read_bytes() == data


def test_control_errors_name_the_board():
    fpga = FakeFpga(fail={CMD["config_fpga"]})
    try:   # the fake replies at once; the timeout only bounds a failure
        with Dca1000Control(host="127.0.0.1", board=fpga.addr, port=0, timeout=STALL_S) as ctl:
            ctl.connect()
            with pytest.raises(OSError, match=rf"DCA1000 at 127.0.0.1:{fpga.addr[1]}: config_fpga failed with status 0x0001"):
                ctl.configure()
    finally:
        fpga.close()
    with Dca1000Control(host="127.0.0.1", board=("127.0.0.1", 9), port=0, timeout=0.2) as ctl:
        with pytest.raises(OSError, match=r"DCA1000 at 127.0.0.1:9: no reply to system_connect"):
            ctl.connect()
