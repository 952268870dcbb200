"""Every bad input is one line on stderr naming the file or the option, with a known exit status and no
traceback (a user's mistake is not a crash); other exceptions keep their traceback, and --debug shows it on every subcommand."""


import numpy as np
import pytest

from millipcd.cli.main import main

CONTAINER = "{'a': 1}\nFRAME_START\nHEADER: %s\nPAYLOAD_LEN: 0\n\nFRAME_END\n"
FULL = ("{'version': 1, 'total_packet_len': 40, 'platform': 1, 'frame_number': 1, 'time_cpu_cycles': 0, "
        "'num_detected_obj': 0, 'num_tlvs': 0, 'subframe_number': %s}")


@pytest.fixture(scope="module")
def files(tmp_path_factory, real_captures):
    """Bad inputs, each a file or folder, written once."""
    d = tmp_path_factory.mktemp("bad")
    dca = real_captures / "iwr6843isk_dca1000_mmwave_eyes"
    f = {"dir": d, "dca": dca}
    for name, header in {"missing_key": "{'version': 1}", "string_value": FULL % "'x'",
                         "over_2_32": FULL % (1 << 32), "list": "[1, 2]"}.items():
        (d / f"{name}.bin").write_text(CONTAINER % header)
        f[name] = d / f"{name}.bin"
    f["random"] = d / "random.bin"
    f["random"].write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    f["latin1"] = d / "latin1.json"
    f["latin1"].write_bytes(b'{"snr_db": 12, "note": "caf\xe9"}')
    room = d / "room"
    room.mkdir()
    (room / "room.json").write_bytes(b'{"name": "caf\xe9"}')
    f["room"] = room
    f["garbage_pt"] = d / "garbage.pt"
    f["garbage_pt"].write_bytes(b"not a checkpoint at all\n" * 10)
    run = d / "run"
    run.mkdir()
    (run / "last.pt").write_bytes(b"")
    f["run"] = run
    return f


# (argv with {placeholders} from ``files``, exit status, text the one line must hold)
CASES = [
    (["hw", "parse-uart", "{missing_key}"], 1, "lacks 'total_packet_len'"),
    (["hw", "parse-uart", "{string_value}"], 1, "subframe_number is 'x'"),
    (["hw", "parse-uart", "{over_2_32}"], 1, "not an integer in [0, 2^32)"),
    (["hw", "parse-uart", "{list}"], 1, "HEADER is a list"),
    (["hw", "parse-uart", "{random}"], 1, "no UART frame found in 4000 bytes"),
    (["hw", "parse-uart", "{dca}/adc_data.bin"], 1, "16-bit samples"),
    (["hw", "parse-uart", "{dir}"], 1, "is a folder"),
    (["simulate", "{room}", "-o", "{dir}/x.capture.h5", "--fps", "0"], 2, "argument --fps: must be > 0"),
    (["simulate", "{room}", "-o", "{dir}/x.capture.h5"], 1, "room.json"),
    (["image", "{dir}/none.capture.h5", "-o", "{dir}/x.ply", "--config", "{latin1}"], 1, "latin1.json: not a text"),
    (["image", "{dir}/none.capture.h5", "-o", "{dir}/x.ply", "--frames", "10:abc"], 2, "argument --frames"),
    (["hw", "import", "--adc", "{dca}/adc_data.bin", "--config", "{dca}/mmwaveDevice.mmwave.json",
      "--poses", "{latin1}", "-o", "{dir}/imp.capture.h5"], 1, "latin1.json: not a text pose file"),
    (["dataset", "build", "-o", "{dir}/ds", "--split", "a:b"], 2, "argument --split"),
    (["dataset", "build", "-o", "{dir}/ds", "--rooms", "0"], 2, "argument --rooms: must be >= 1"),
    (["train", "--data", "{dir}", "-o", "{dir}/r", "--batch-size", "0"], 2, "argument --batch-size: must be >= 1"),
    (["train", "--data", "{dir}", "-o", "{dir}/r", "--epochs", "0"], 2, "argument --epochs: must be >= 1"),
    (["train", "--data", "{dir}", "-o", "{dir}/r", "--lr", "-1"], 2, "argument --lr: must be > 0"),
    (["train", "--data", "{dir}", "-o", "{dir}/r", "--model-option", "nosuch=1"], 1,
     "--model-option nosuch=...: 'nosuch' is not a field"),
    (["train", "--data", "{dir}", "-o", "{run}"], 1, "use --resume"),
    (["reconstruct", "{dir}/none.capture.h5", "-o", "{dir}/x.ply", "--poses", "0"], 2, "argument --poses"),
    (["reconstruct", "{dir}/none.capture.h5", "-o", "{dir}/x.ply", "--checkpoint", "{garbage_pt}"], 1,
     "garbage.pt: not a readable torch checkpoint (a torch checkpoint is a zip archive"),
    (["evaluate", "--data", "{dir}", "-o", "{dir}/rep", "--workers", "0"], 2, "argument --workers"),
    (["view", "{dir}/x.ply", "--frames", "1:2:3"], 2, "argument --frames"),
    (["room", "generate", "--seed", "-1", "-o", "{dir}/g"], 2, "argument --seed: must be >= 0"),
]


@pytest.mark.parametrize("argv, status, text", CASES, ids=[" ".join(c[0][:2]) + f" #{i}" for i, c in enumerate(CASES)])
def test_bad_input_is_one_line(files, capsys, argv, status, text):
    argv = [a.format(**files) for a in argv]
    try:
        rc = main(argv)
    except SystemExit as e:   # argparse exits
        rc = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == status, err
    assert len(lines) == 1 and "Traceback" not in err, err
    prog = "millipcd " + " ".join(argv[:2] if argv[0] in ("hw", "dataset", "room") else argv[:1])
    assert lines[0].startswith(prog + ": error: "), lines[0]   # names the subcommand
    assert text in lines[0], lines[0]


def test_error_prefix_names_the_subcommand(files, capsys):
    assert main(["hw", "parse-uart", str(files["dir"])]) == 1
    assert capsys.readouterr().err.startswith("millipcd hw parse-uart: error: ")


def test_debug_on_every_subcommand_shows_the_traceback(files):
    with pytest.raises(IsADirectoryError):
        main(["hw", "parse-uart", str(files["dir"]), "--debug"])
    with pytest.raises(IsADirectoryError):
        main(["--debug", "hw", "parse-uart", str(files["dir"])])


def test_other_exceptions_keep_their_traceback(monkeypatch, files):
    import millipcd.cli.hw as hw

    def bug(args):
        raise KeyError("a bug, not bad input")
    monkeypatch.setattr(hw, "run_parse_uart", bug)
    with pytest.raises(KeyError):
        main(["hw", "parse-uart", str(files["random"])])


def test_defaults_are_in_help(capsys):
    for argv, texts in ((["dataset", "build", "--help"], ["(default 10)", "(default 2)", "default 8:1:1"]),
                        (["evaluate", "--help"], ["(default test)"])):
        with pytest.raises(SystemExit):
            main(argv)
        out = " ".join(capsys.readouterr().out.split())
        for t in texts:
            assert t in out, (argv, t)


def test_dataset_build_says_which_splits_stay_empty(capsys):
    from millipcd.cli.dataset import _warn_empty_splits

    _warn_empty_splits(9, (8, 1, 1))
    err = capsys.readouterr().err
    assert "leave the test split empty (train 8, val 1, test 0); use --rooms 10 or more" in err
    _warn_empty_splits(10, (8, 1, 1))
    _warn_empty_splits(3, (0, 0, 1))   # 0 in the pattern: an empty split is what was asked for
    assert capsys.readouterr().err == ""


def test_info_marks_truncated_provenance():
    from millipcd.cli.info import format_summary

    s = {"path": "x", "source": "sim", "format_version": 1, "frames": 1, "duration_s": 0.0, "frame_rate_hz": None,
         "adc_shape": [1], "path_length_m": 0.0, "ground_truth_points": 1, "sim_datasets": [],
         "radar": {"name": "r", "start_frequency_ghz": 60, "slope_mhz_per_us": 1, "sample_rate_msps": 1, "samples": 1,
                   "loops": 1, "tx": 1, "rx": 1, "bandwidth_ghz": 1, "range_resolution_m": 1, "max_range_m": 1,
                   "frame_period_ms": 1},
         "provenance": {"generator": "g" * 500}}
    line = format_summary(s).splitlines()[-1]
    assert "…" in line and "--json" in line
    s["provenance"] = {"generator": "short"}
    assert "…" not in format_summary(s)


def test_room_commands_take_output(tmp_path, capsys):
    assert main(["room", "builtin", "small_office", "--output", str(tmp_path / "r"), "--no-preview"]) == 0
    assert (tmp_path / "r" / "room.json").is_file()
    assert main(["room", "builtin", "small_office", "--out", str(tmp_path / "r2"), "--no-preview"]) == 0


def test_parse_uart_drops_implausible_points_of_the_real_recording(real_captures, capsys):
    import json

    uart = real_captures / "iwr6843isk_uart_syncloss_juhasch"
    assert main(["hw", "parse-uart", str(uart / "raw_radar_data_20250808_162518.bin"), "--json",
                 "--cfg", str(uart / "user_profile_at_commit.cfg")]) == 0
    out = capsys.readouterr()
    frames = [json.loads(ln) for ln in out.out.splitlines()]
    summary = frames.pop()
    assert summary["points"] + summary["dropped_points"] == 790 and summary["dropped_points"] >= 144
    pts = np.array([p for f in frames for p in f["points"]]).reshape(-1, 4)
    assert np.linalg.norm(pts[:, :3], axis=1).max() < 11.3 and np.abs(pts[:, 3]).max() < 19.5
    assert "points dropped as implausible" in out.err and len(out.err.strip().splitlines()) == 1


def test_model_options_that_make_no_valid_model_are_named(tmp_path, capsys):
    from millipcd.data import write_toy_dataset

    data = write_toy_dataset(tmp_path / "ds", n_train=2, n_val=1, input_points=64, output_points=128, seed=0)
    for option, text in (('children="abc"', 'children="abc": expected int'),
                         ("frame=nosuch", "frame 'nosuch' is not one of"),
                         # the default preset's decoder is the local one: the global decoder's fields are not its own
                         ("ratios=[2,2,2]", "'ratios' is not a field of the local decoder's config (--preset surface; "
                                            "fields: input_points,")):
        rc = main(["train", "--data", str(data), "-o", str(tmp_path / "r"), "--quiet", "--model-option", option])
        err = capsys.readouterr().err
        assert rc == 1 and len(err.strip().splitlines()) == 1, err
        assert err.startswith("millipcd train: error: --model-option ") and text in err, err
