"""Serial control against a fake board on pseudo-terminals that replays the real UART recording.

Recordings stop on a byte count (the stream's length), not after a time without data: nothing here
depends on how fast the machine is. Timeouts only bound a failure."""

import json

import numpy as np
import pytest

from hardware.iwr6843 import Board, BoardError, record
from hardware.ticfg import TiCfg, radar_to_cfg
from hardware.tlv import container_to_stream, encode_packet, load_dump, parse_stream, read_debug_container
from millipcd.cli.main import main
from millipcd.radar import IWR6843ISK
from millipcd.testing.fake_board import FakeBoard


@pytest.fixture
def patient_board(monkeypatch):
    """`hw record` builds its Board with the 2 s reply timeout meant for a real board; give the fake one,
    a thread on a loaded machine, as long as it needs (the timeout only bounds a failure)."""
    from hardware import iwr6843

    class PatientBoard(iwr6843.Board):
        def __init__(self, *a, **kw):
            super().__init__(*a, **{**kw, "timeout": 60.0})

    monkeypatch.setattr(iwr6843, "Board", PatientBoard)


@pytest.fixture(scope="module")
def real_stream(uart_dir):
    return container_to_stream(read_debug_container(uart_dir / "raw_radar_data_20250808_162518.bin")[1])


def test_configure_and_record_byte_for_byte(uart_dir, real_stream, tmp_path):
    cfg = TiCfg.read(uart_dir / "user_profile_at_commit.cfg")
    with FakeBoard(real_stream, chunk=333) as fake:
        with Board(fake.cli_port, fake.data_port, timeout=60.0) as board:
            assert any("03.06.02.00" in ln for ln in board.version_lines)
            board.configure(cfg)
            board.start()
            summary = record(board, tmp_path / "dump.bin", max_bytes=len(real_stream), log=lambda m: None)
        sent = [ln for ln in cfg.lines_to_send() if ln != "sensorStart"]
        assert fake.received == ["version"] + sent + ["sensorStart", "sensorStop"]
    assert (tmp_path / "dump.bin").read_bytes() == real_stream
    assert summary["bytes"] == len(real_stream)
    keys = ("frames", "points", "damaged", "skipped_bytes", "dropped_points")
    assert {k: summary[k] for k in keys} == parse_stream(real_stream)[1]
    data, index = load_dump(tmp_path / "dump.bin")
    assert index[-1, 0] == len(real_stream) and np.all(np.diff(index[:, 1]) >= 0)


def test_read_frame_in_order():
    stream = b"".join(encode_packet(k, np.full((k, 4), 0.5)) for k in range(1, 6))
    with FakeBoard(stream) as fake, Board(fake.cli_port, fake.data_port, timeout=60.0) as board:
        board.configure(radar_to_cfg(IWR6843ISK))
        board.start()
        frames = [board.read_frame() for _ in range(4)]
    assert [f.frame_number for f in frames] == [1, 2, 3, 4] and not any(f.damaged for f in frames)
    assert [len(f.points) for f in frames] == [1, 2, 3, 4]


def test_error_reply_names_the_cfg_line(uart_dir):
    cfg = TiCfg.read(uart_dir / "user_profile_at_commit.cfg")
    line = next(c.line for c in cfg.commands if c.name == "cfarCfg")
    with FakeBoard(reject=("cfarCfg",)) as fake, Board(fake.cli_port, fake.data_port, timeout=60.0) as board:
        with pytest.raises(BoardError, match=rf"user_profile_at_commit.cfg:{line} 'cfarCfg .*' rejected by the board: Error -1"):
            board.configure(cfg)
    with FakeBoard() as fake, Board(fake.cli_port, fake.data_port, timeout=60.0) as board:
        with pytest.raises(BoardError, match="'bogusCmd 1 2' rejected by the board: 'bogusCmd' is not recognized"):
            board.send("bogusCmd 1 2")


def test_silent_data_port_is_named(tmp_path):
    with FakeBoard(b"") as fake, Board(fake.cli_port, fake.data_port, timeout=60.0) as board:
        board.start()
        logs = []
        s = record(board, tmp_path / "d.bin", seconds=0.0, log=logs.append)   # nothing comes: stop at once
    assert s["bytes"] == 0 and any(f"{fake.data_port}: no data at 921600 baud" in m for m in logs)


def test_silent_or_missing_port_is_named():
    with FakeBoard(silent=True) as fake:
        board = Board(fake.cli_port, fake.data_port, timeout=0.3)
        with pytest.raises(BoardError, match=rf"{fake.cli_port}: no reply to 'version' at 115200 baud.*not the CLI port"):
            board.connect()
        board.close()
    with pytest.raises(BoardError, match="/dev/no-such-port: cannot open the CLI port"):
        Board("/dev/no-such-port", "/dev/null").connect()


def test_cli_record_then_parse(uart_dir, real_stream, tmp_path, capsys, patient_board):
    # --max-bytes ends the recording; --idle-stop (a finite number > 0, as hw record checks) only bounds a failure
    with FakeBoard(real_stream) as fake:
        rc = main(["hw", "record", "--cli-port", fake.cli_port, "--data-port", fake.data_port,
                   "--cfg", str(uart_dir / "user_profile_at_commit.cfg"), "-o", str(tmp_path / "r.bin"),
                   "--max-bytes", str(len(real_stream)), "--idle-stop", "60"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["bytes"] == len(real_stream)
    assert main(["hw", "parse-uart", str(tmp_path / "r.bin"), "--json"]) == 0
    lines = [json.loads(ln) for ln in capsys.readouterr().out.strip().splitlines()]
    # 243 of the 790 points are byte-shifted garbage (|xyz| up to 1e29 m, denormals): dropped, counted, never output
    assert lines[-1] == {"frames": 56, "points": 547, "damaged": 56, "skipped_bytes": 0, "dropped_points": 243,
                         "points_frame": "the radar frame (x forward/boresight, y left, z up) [m]"}
    assert len(lines) == 57 and all("t_host" in ln for ln in lines[:-1])
    first = lines[0]
    assert first["frame_number"] == 1 and len(first["points"]) + first["dropped_points"] == 28
    np.testing.assert_allclose(first["points"][0], [0.21303, -0.1572, 0, 0], atol=1e-4)


def test_cli_record_with_dca1000(dca_dir, uart_dir, real_stream, tmp_path, capsys, monkeypatch, patient_board):
    from hardware import dca1000_udp
    from millipcd.testing.fake_dca1000 import STALL_S, FakeFpga

    # The recorder binds port 0 and the fake board sends to the port it got (no port found free, closed
    # and handed on: another process could take it in between). The fake streams everything before it
    # answers record_start, paced on what the recorder took, so the control waits up to STALL_S.
    recorders = []

    class Recorder(dca1000_udp.UdpRecorder):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            recorders.append(self)

    class Control(dca1000_udp.Dca1000Control):
        def __init__(self, *a, **kw):
            super().__init__(*a, **{**kw, "timeout": STALL_S})

    monkeypatch.setattr(dca1000_udp, "UdpRecorder", Recorder)
    monkeypatch.setattr(dca1000_udp, "Dca1000Control", Control)
    adc = (dca_dir / "adc_data.bin").read_bytes()
    fpga = FakeFpga(lambda: recorders[-1], adc)
    try:
        with FakeBoard(real_stream) as fake:
            rc = main(["hw", "record", "--cli-port", fake.cli_port, "--data-port", fake.data_port,
                       "--cfg", str(uart_dir / "user_profile_at_commit.cfg"), "-o", str(tmp_path / "r.bin"),
                       "--max-bytes", str(len(real_stream)), "--idle-stop", "60",
                       "--adc-out", str(tmp_path / "adc.bin"), "--dca-host", "127.0.0.1",
                       "--dca-board", f"127.0.0.1:{fpga.addr[1]}", "--dca-data-port", "0",
                       "--dca-config-port", "0"])
    finally:
        fpga.close()
    assert rc == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["bytes"] == len(real_stream) and summary["adc"]["packets_lost"] == 0
    assert (tmp_path / "adc.bin").read_bytes() == adc and (tmp_path / "r.bin").read_bytes() == real_stream
