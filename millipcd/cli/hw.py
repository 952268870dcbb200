"""``millipcd hw ...``: real IWR6843ISK recordings.

    hw import --adc BIN --config CFG|JSON [--pose-file F] [--cloud PLY] -o SCAN.capture.h5
    hw parse-uart DUMP [--json] [--config CFG] [-o OUT.ply|.csv|.pcd|.npz] [--ti-frame]
    hw record --cli-port P --data-port P --config CFG -o OUT [--seconds T]

The TI configuration is ``--config`` and a pose file ``--pose-file`` in every subcommand; the earlier
spellings ``--cfg``, ``--poses`` (a pose file) and ``--frames`` (of ``record``) are hidden aliases.
    hw import-grid FOLDER -o OUT.capture.h5 ...  ·  hw grid-scan CAPTURE -o OUT   (millipcd/cli/grid.py)
"""

from __future__ import annotations

import json
import sys

from millipcd.cli.config_options import hidden_alias
from millipcd.cli.types import finite_float, int_in, positive_float, positive_int

port = int_in(0, 65535)   # 0: any free port


def register(sub):
    p = sub.add_parser("hw", help="real IWR6843ISK recordings: import, UART parsing, recording")
    hw = p.add_subparsers(dest="hw_command", metavar="HW_COMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    q = hw.add_parser("import", help="DCA1000 raw ADC (+ phone poses, point cloud) -> capture")
    q.add_argument("--adc", required=True, help="DCA1000 adc_data.bin")
    q.add_argument("--config", required=True, help="TI .cfg or mmWave Studio *.mmwave.json")
    q.add_argument("--layout", choices=("iiqq", "qqii", "iqiq", "real"),
                   help="ADC sample layout (default: from the config; .cfg with LVDS from the demo -> qqii)")
    q.add_argument("--pose-file", metavar="FILE", help="phone poses: TUM 't x y z qx qy qz qw' or ARCore-style CSV")
    hidden_alias(q, "--poses", "--pose-file")
    q.add_argument("--pose-format", choices=("auto", "tum", "arcore"), default="auto")
    q.add_argument("--extrinsic", help="JSON {'rotation_deg': [rx, ry, rz], 'translation': [x, y, z]} or a "
                   "4x4 'phone_T_radar' matrix: the radar's pose in the phone's frame")
    q.add_argument("--clock-offset", default="auto", help="radar time = phone time + OFFSET [s]; 'auto' "
                   "(default): estimated from radar and phone motion; 'start': first pose at the first frame")
    q.add_argument("--t0", type=finite_float, default=0.0, help="time of the first radar frame on the radar clock [s]")
    q.add_argument("--cloud", help="phone point cloud (PLY) -> ground truth visible along the trajectory")
    q.add_argument("--gt-points", type=positive_int, default=200_000,
                   help="downsample the ground truth to this many (default 200000)")
    q.add_argument("--trim-tail", type=int, default=None, metavar="K",
                   help="drop the last K samples of every chirp (default: the corrupt ones, found from their "
                        "magnitude; 0 keeps all); the capture's num_samples says what was kept")
    q.add_argument("-o", "--output", required=True, help="output *.capture.h5")
    q.add_argument("--overwrite", action="store_true")
    q.add_argument("--json", action="store_true", help="print the import report as JSON")
    q.set_defaults(func=run_import)

    q = hw.add_parser("parse-uart", help="decode a UART data-port dump (out-of-box demo TLVs)")
    q.add_argument("dump", help="raw dump (hw record) or an xwr68xxisk debug container")
    q.add_argument("--json", action="store_true", help="JSON Lines: one object per frame, then a summary")
    q.add_argument("--config", metavar="CFG", help="the TI .cfg the board ran: points beyond its unambiguous range "
                   "or speed are dropped (default limits: 100 m, 100 m/s)")
    hidden_alias(q, "--cfg", "--config")
    q.add_argument("-o", "--output", metavar="OUT", help="write every frame's points to a .ply, .csv, .pcd or .npz "
                   "(by extension: xyz, velocity, frame, snr_db, noise_db[, t_host]) instead of listing them")
    q.add_argument("--ti-frame", action="store_true", help="keep TI's frame (x right, y forward, z up) instead of "
                   "the radar frame of the other commands (x forward, y left, z up)")
    q.set_defaults(func=run_parse_uart)

    q = hw.add_parser("record", help="configure a board over its CLI port and record the data port")
    q.add_argument("--cli-port", required=True, help="CLI/user UART, e.g. /dev/ttyUSB0 (115200 baud)")
    q.add_argument("--data-port", required=True, help="data UART, e.g. /dev/ttyUSB1 (921600 baud)")
    q.add_argument("--config", metavar="CFG", required=True, help="TI .cfg sent line by line")
    hidden_alias(q, "--cfg", "--config")
    q.add_argument("--cli-baud", type=positive_int, default=115200, help="(default 115200)")
    q.add_argument("--data-baud", type=positive_int, default=921600, help="(default 921600)")
    q.add_argument("--seconds", type=positive_float, help="stop after this long (default: until Ctrl-C)")
    q.add_argument("--max-frames", type=positive_int, metavar="N", help="stop after this many frames")
    hidden_alias(q, "--frames", "--max-frames")
    q.add_argument("--idle-stop", type=positive_float, default=5.0, help="stop after this long without data [s] (default 5)")
    q.add_argument("--max-bytes", type=positive_int, help="stop once this many bytes are recorded")
    q.add_argument("-o", "--output", required=True, help="raw dump; timestamps go to OUT.times.csv")
    q.add_argument("--adc-out", help="also record raw ADC from a DCA1000 to this .bin (the cfg must stream "
                   "LVDS: lvdsStreamCfg -1 0 1 0); its loss report goes to ADC_OUT.loss.json")
    q.add_argument("--dca-host", default="192.168.33.30", help="this host's address on the DCA1000 link")
    q.add_argument("--dca-board", default="192.168.33.180:4096", help="the DCA1000's configuration address")
    q.add_argument("--dca-data-port", type=port, default=4098, help="UDP port the DCA1000 sends data to")
    q.add_argument("--dca-config-port", type=port, default=4096, help="UDP port its replies come to")
    q.set_defaults(func=run_record)

    from millipcd.cli import grid

    grid.register_hw(hw)


def run_parse_uart(args):
    from hardware.tlv import (
        FRAME_NAMES,
        TlvParser,
        describe_bytes,
        frames_to_cloud,
        load_dump,
        radar_to_ti_frame,
        stamp_frames,
    )
    from millipcd.errors import InputError, plural
    from millipcd.pointcloud import cloud_format

    if args.output:
        cloud_format(args.output)

    radar = None
    if args.config:
        from hardware.ticfg import TiCfg

        radar = TiCfg.read(args.config).setup().radar
    notes = []
    data, index = load_dump(args.dump, notes)
    parser = TlvParser(radar=radar)
    frames = parser.feed(data) + parser.close()
    if not frames and notes and not data:
        raise InputError(f"{args.dump}: no complete record in this debug container ({len(notes)} "
                         f"problem{'s' if len(notes) > 1 else ''}, first: {notes[0].split(': ', 1)[-1]})")
    if not frames:
        raise InputError(f"{args.dump}: no UART frame found in {len(data)} bytes (no magic word "
                         f"02 01 04 03 06 05 08 07 with a valid header); {describe_bytes(data)}")
    stamp_frames(frames, index)
    for note in notes:   # damaged container records (the complete ones were kept)
        print(f"{args._prog}: warning: {note}", file=sys.stderr)
    if parser.dropped_points:
        print(f"{args._prog}: warning: {args.dump}: {parser.dropped_points} of "
              f"{parser.points + parser.dropped_points} points dropped as implausible (beyond "
              f"{parser.max_range:.4g} m or {parser.max_speed:.4g} m/s, absurd SNR, or denormal values: "
              "byte loss shifts floats)", file=sys.stderr)
    frame_name = FRAME_NAMES["ti" if args.ti_frame else "radar"]
    if args.output:
        cloud, _ = frames_to_cloud(frames, ti_frame=args.ti_frame)
        cloud.save(args.output, comment=f"hw parse-uart {args.dump}: points in {frame_name}")
        if not args.json:
            print(f"{args.output}: {plural(len(cloud), 'point')} of {plural(len(frames), 'frame')}, in "
                  f"{frame_name}")
            return 0
    if args.ti_frame:   # the listing too
        for f in frames:
            f.points[:, :3] = radar_to_ti_frame(f.points[:, :3])
    try:
        _print_frames(frames, parser.summary(), args.json, sys.stdout, frame_name)
    except BrokenPipeError:  # e.g. piped into head: not an error
        sys.stdout = open("/dev/null", "w")
    return 0


def _print_frames(frames, s: dict, as_json: bool, out, frame_name: str):
    from millipcd.errors import plural

    for f in frames:
        if as_json:
            out.write(json.dumps(f.to_json()) + "\n")
            continue
        state = "damaged: " + "; ".join(f.problems) if f.damaged else "ok"
        out.write(f"frame {f.frame_number} at byte {f.offset}: {plural(len(f.points), 'point')} ({state})\n")
        for x, y, z, v in f.points:
            out.write(f"  x {x:8.3f}  y {y:8.3f}  z {z:8.3f} m  v {v:7.3f} m/s\n")
    if as_json:
        out.write(json.dumps({**s, "points_frame": frame_name}) + "\n")
    else:
        out.write(f"{plural(s['frames'], 'frame')}, {plural(s['points'], 'point')}, {s['damaged']} damaged, "
                  f"{plural(s['skipped_bytes'], 'byte')} skipped, {plural(s['dropped_points'], 'implausible point')} "
                  f"dropped; points in {frame_name}\n")
    out.flush()


def run_import(args):
    from hardware.importer import import_capture

    offset = args.clock_offset
    if offset not in ("auto", "start"):
        try:
            offset = float(offset)
        except ValueError:
            raise ValueError(f"--clock-offset {offset!r}: expected seconds, 'auto' or 'start'") from None
    report = import_capture(
        adc=args.adc, config=args.config, output=args.output, layout=args.layout, poses=args.pose_file,
        pose_format=args.pose_format, extrinsic=args.extrinsic, clock_offset=offset, t0=args.t0,
        cloud=args.cloud, gt_points=args.gt_points, overwrite=args.overwrite, trim_tail=args.trim_tail,
        log=lambda m: print(m, file=sys.stderr))
    if args.json:
        print(json.dumps(report))
    else:
        from millipcd.errors import plural

        poses = "static identity pose" if report["poses"] == "static" else f"poses from {report['poses']}"
        print(f"{report['output']}: {plural(report['frames'], 'frame')} ({poses}, layout {report['layout']}"
              + (f", {plural(report['dropped_bytes'], 'trailing byte')} dropped" if report["dropped_bytes"] else "")
              + ")")
    return 0


def run_record(args):
    from hardware.iwr6843 import Board, record
    from hardware.ticfg import TiCfg

    cfg = TiCfg.read(args.config)
    setup = cfg.setup()  # refuse a configuration the importer could not describe, before touching the board
    log = lambda m: print(m, file=sys.stderr)  # noqa: E731
    dca = _start_dca(args) if args.adc_out else None
    try:
        with Board(args.cli_port, args.data_port, cli_baud=args.cli_baud, data_baud=args.data_baud) as board:
            board.configure(cfg)
            board.start()
            s = record(board, args.output, seconds=args.seconds, frames=args.max_frames, idle_timeout=args.idle_stop,
                       log=log, max_bytes=args.max_bytes, radar=setup.radar)
    finally:
        if dca is not None:
            s_adc = _stop_dca(*dca)
    if dca is not None:
        s["adc"] = s_adc
        log(f"{args.adc_out}: {s_adc['bytes_in_file']} bytes, {s_adc['packets_lost']} packets lost")
    print(json.dumps(s))
    return 0


def _start_dca(args):
    """Listen on the data port, then tell the DCA1000 to record (before the radar starts)."""
    import threading

    from hardware.dca1000_udp import Dca1000Control, UdpRecorder

    host, _, port = args.dca_board.rpartition(":")
    rec = UdpRecorder(args.adc_out, host=args.dca_host, port=args.dca_data_port)
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("report", rec.run(idle_timeout=None)), daemon=True)
    thread.start()
    ctl = Dca1000Control(host=args.dca_host, board=(host, int(port)), port=args.dca_config_port)
    try:
        ctl.connect()
        ctl.configure()
        ctl.start()
    except OSError:
        rec.stop()
        thread.join()
        ctl.close()
        raise
    return ctl, rec, thread, result


def _stop_dca(ctl, rec, thread, result) -> dict:
    import dataclasses

    try:
        ctl.stop()
    finally:
        ctl.close()
        rec.stop()
        thread.join()
    return dataclasses.asdict(result["report"])
