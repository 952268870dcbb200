"""The options of ``simulate``, ``dataset build``/``derive``/``from-captures`` and ``study`` are generated from
their config dataclasses (``millipcd.cli.config_options``): each parser default is its field's default (so a
hand-copied default cannot drift), no option gives the dataclass's default config, a bad value is a one-line
error, the old spellings of renamed options still work without being shown, and ``hw import-grid
--pose-file`` refuses the grid options it would ignore. Nothing is simulated here."""

import dataclasses

import pytest

from millipcd.cli.config_options import config_fields, config_from_args, config_options
from millipcd.cli.dataset import _nested_dict
from millipcd.cli.main import build_parser, main
from millipcd.patches import PatchConfig
from millipcd.workflows.study import StudyConfig

# each subcommand: (argv it needs, its config class, the options that are not config fields)
COMMANDS = {
    "simulate": (["simulate", "ROOM", "-o", "x.capture.h5"], "sim.simulate.SimConfig",
                 {"output", "specular_only", "diffuse_only", "overwrite", "quiet", "json"}),
    "dataset build": (["dataset", "build", "-o", "ds"], "millipcd.workflows.dataset.BuildConfig",
                      {"output", "workers", "ray"}),
    "dataset from-captures": (["dataset", "from-captures", "c.h5", "-o", "ds"], "millipcd.patches.PatchConfig",
                              {"output", "split", "seed"}),
    "study": (["study", "-o", "st"], "millipcd.workflows.study.StudyConfig", {"output", "quiet"}),
}


def _class(name):
    import importlib

    module, _, cls = name.rpartition(".")
    return getattr(importlib.import_module(module), cls)


def _parse(argv):
    return build_parser().parse_args(argv)


def _actions(args):
    return getattr(args, "_config_actions", None) or args._patch_actions


def _option_dests(argv):
    """The dests of every option of the subcommand's parser (after its deferred options are added)."""
    parser = build_parser()
    parser.parse_args(argv)
    sub = parser
    for word in argv:
        choices = next((a.choices for a in sub._actions if hasattr(a, "choices") and isinstance(a.choices, dict)), {})
        if word not in choices:
            break
        sub = choices[word]
    return {a.dest for a in sub._actions if a.option_strings} - {"help", "debug"}


def _one_line(capsys, argv, code):
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == code and err.count("\n") == 1, err
    return err.strip()


@pytest.mark.parametrize("command", COMMANDS)
def test_every_field_says_whether_it_has_an_option(command):
    argv, name, _ = COMMANDS[command]
    classes = [_class(name)]
    for cls in classes:
        for f in dataclasses.fields(cls):
            assert "cli" in f.metadata, f"{cls.__name__}.{f.name}: no option(...), NO_OPTION or nested() metadata"
            if f.metadata.get("nested"):
                classes.append(type(getattr(cls(), f.name)))


@pytest.mark.parametrize("command", COMMANDS)
def test_parser_defaults_are_the_dataclass_defaults(command):
    """Each generated option's parser default is its field's default (nested fields: the default of the
    field's default), every option is a config field or a listed command option, and no option at all
    gives the dataclass's default config."""
    argv, name, others = COMMANDS[command]
    cls = _class(name)
    args = _parse(argv)
    actions = _actions(args)
    defaults = {dest: default for dest, _, _, default in config_fields(cls)}
    assert set(actions) == set(defaults)
    for dest, action in actions.items():
        assert action.default == defaults[dest] == getattr(args, dest), dest
    assert _option_dests(argv) - set(actions) - set(getattr(args, "_sim_actions", ())) <= others
    cfg = config_from_args(args, cls, actions)
    if command == "dataset build":   # --loops, --rays: unset, the simulator's own (BuildConfig.sim empty)
        from sim.simulate import SimConfig

        assert all(a.default is None for a in args._sim_actions.values())
        assert config_options(args, "SimConfig", {"SimConfig": SimConfig}, args._sim_actions) == {}
    assert cfg == cls()


def test_nested_defaults_are_the_defaults_of_the_outer_config():
    from sim.simulate import SimConfig

    defaults = {dest: default for dest, _, _, default in config_fields(SimConfig)}
    assert defaults["trace.rays"] == SimConfig().trace.rays and defaults["num_loops"] == SimConfig().num_loops
    assert "trace.specular" not in defaults and "front_end" not in defaults   # fields without an option


def test_given_simulate_options_reach_the_config():
    from millipcd.cli.simulate import sim_config
    from sim.simulate import SimConfig
    from sim.trajectory import PoseErrorModel

    cfg = sim_config(_parse([*COMMANDS["simulate"][0], "--seconds", "2", "--loops", "2", "--rays", "500",
                             "--max-depth", "3", "--keyframe-every", "1", "--no-noise", "--no-hidden",
                             "--no-through-wall", "--sionna-diffuse", "--pose-error", "--specular-only",
                             "--fixed-scattering"]))
    assert (cfg.seconds, cfg.num_loops, cfg.keyframe_every, cfg.noise, cfg.hidden, cfg.through_wall) == \
        (2.0, 2, 1, False, False, False)
    assert SimConfig().incidence_roughness and not cfg.incidence_roughness
    assert (cfg.diffuse, cfg.pose_error) == ("sionna", PoseErrorModel())
    assert (cfg.trace.rays, cfg.trace.max_depth, cfg.trace.diffuse, cfg.paths) == (500, 3, False, "specular")
    assert sim_config(_parse([*COMMANDS["simulate"][0], "--diffuse-only"])).paths == "diffuse"


def test_given_dataset_options_reach_the_config():
    from millipcd.workflows.dataset import BuildConfig
    from sim.simulate import SimConfig

    args = _parse(["dataset", "build", "-o", "ds", "--style", "B", "--poses", "12", "--gt-max-range", "4",
                   "--split", "1:0:1", "--loops", "1", "--rays", "2000"])
    sim = _nested_dict(config_options(args, "SimConfig", {"SimConfig": SimConfig}, args._sim_actions))
    cfg = config_from_args(args, BuildConfig, args._config_actions, sim=sim)
    assert (cfg.style, cfg.patch.poses, cfg.patch.max_range, cfg.split) == ("B", 12, 4.0, (1, 0, 1))
    assert cfg.sim == {"num_loops": 1, "trace": {"rays": 2000}}   # as build.json stores it
    args = _parse(["dataset", "derive", "src", "-o", "ds", "--output-points", "4096"])
    assert all(a.default is None for a in args._patch_actions.values())   # the source's settings
    assert config_options(args, "PatchConfig", {"PatchConfig": PatchConfig}, args._patch_actions) == \
        {"output_points": 4096}


def test_given_study_options_reach_the_config():
    args = _parse(["study", "-o", "st", "--split-a", "2:1:1", "--ablations", "no_score", "poses_500",
                   "--rays", "900", "--epochs", "3"])
    cfg = config_from_args(args, StudyConfig, args._config_actions)
    assert (cfg.split_a, cfg.ablations, cfg.rays, cfg.epochs) == ((2, 1, 1), ("no_score", "poses_500"), 900, 3)


def test_help_comes_from_the_field_metadata(capsys):
    for argv in (["simulate", "--help"], ["dataset", "build", "--help"], ["study", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
    text = " ".join(capsys.readouterr().out.split())
    assert "--rays RAYS rays per traced pose (default 20000, at most 10,000,000)" in text
    assert "--seconds SECONDS scan duration [s] (default 15, at most 3600)" in text
    assert "--loops LOOPS chirp loops per frame; the board's profile has 16 (default: the simulator's, 4)" in text
    assert "--split TRAIN:VAL:TEST train:val:test pattern cycled over room index (0:0:1: all test) " \
           "(default 8:1:1)" in text
    assert "--stride STRIDE frames between patch starts (default 125)" in text   # study's own default


@pytest.mark.parametrize("argv, message", [
    (["simulate", "R", "-o", "x.capture.h5", "--rays", "0"], "argument --rays: must be >= 1, got '0'"),
    (["simulate", "R", "-o", "x.capture.h5", "--seconds", "4000"], "argument --seconds: must be <= 3600, got '4000'"),
    (["simulate", "R", "-o", "x.capture.h5", "--loops", "two"], "argument --loops: expected an integer, got 'two'"),
    (["simulate", "R", "-o", "x.capture.h5", "--no-such-option"], "unrecognized arguments: --no-such-option"),
    (["dataset", "build", "-o", "ds", "--style", "C"], "argument --style: invalid choice: 'C'"),
    (["dataset", "build", "-o", "ds", "--split", "1:2"], "argument --split: expected 3 counts >= 0"),
    (["dataset", "build", "-o", "ds", "--gt-max-range", "0"], "argument --gt-max-range: must be > 0, got '0'"),
    (["dataset", "derive", "src", "-o", "ds", "--poses", "-1"], "argument --poses: must be >= 1, got '-1'"),
    (["study", "-o", "st", "--ablations", "bogus"], "argument --ablations: invalid choice: 'bogus'"),
    (["study", "-o", "st", "--lr", "0"], "argument --lr: must be > 0, got '0'"),
])
def test_a_bad_value_is_a_one_line_error_naming_the_option(capsys, argv, message):
    assert message in _one_line(capsys, argv, 2)


# (old spelling, new spelling, argv with the new one, the dest both set)
ALIASES = [
    ("--poses", "--pose-file", ["hw", "import", "--adc", "a.bin", "--config", "c.cfg", "-o", "x.h5",
                                "--pose-file", "p.txt"], "pose_file"),
    ("--poses", "--pose-file", ["hw", "import-grid", "rec", "-o", "x.h5", "--pose-file", "p.txt"], "pose_file"),
    ("--cfg", "--config", ["hw", "parse-uart", "dump.bin", "--config", "c.cfg"], "config"),
    ("--cfg", "--config", ["hw", "record", "--cli-port", "a", "--data-port", "b", "-o", "r", "--config", "c.cfg"],
     "config"),
    ("--frames", "--max-frames", ["hw", "record", "--cli-port", "a", "--data-port", "b", "--config", "c.cfg",
                                  "-o", "r", "--max-frames", "7"], "max_frames"),
    ("--no-progress", "--quiet", ["image", "c.h5", "-o", "x.ply", "--quiet"], "quiet"),
    ("--no-progress", "--quiet", ["view", "x.ply", "--quiet"], "quiet"),
    ("--config", "--imaging-config", ["image", "c.h5", "-o", "x.ply", "--imaging-config", "i.json"],
     "imaging_config"),
    ("--out", "--output", ["room", "builtin", "small_office", "--output", "r"], "output"),
]


@pytest.mark.parametrize("old, new, argv, dest", ALIASES, ids=[f"{a[2][:2]} {a[0]}" for a in ALIASES])
def test_an_old_spelling_still_works_and_is_hidden(capsys, old, new, argv, dest):
    old_argv = [old if a == new else a for a in argv]
    assert getattr(_parse(old_argv), dest) == getattr(_parse(argv), dest) not in (None, False)
    words = 2 if argv[0] in ("hw", "room") else 1
    with pytest.raises(SystemExit):
        main([*argv[:words], "--help"])
    shown = capsys.readouterr().out.split()
    assert any(w.strip("[],") == new for w in shown) and not any(w.strip("[],") == old for w in shown)


def test_record_still_requires_the_ti_configuration(capsys):
    err = _one_line(capsys, ["hw", "record", "--cli-port", "a", "--data-port", "b", "-o", "r"], 2)
    assert "the following arguments are required: --config" in err


@pytest.mark.parametrize("given, named", [
    (["--cloud", "gt.ply"], "--cloud: not used with --pose-file"),
    (["--step-h", "0.02", "--positions", "3x16"], "--step-h and --positions: not used with --pose-file"),
    (["--step-v", "0.002", "--cloud", "gt.ply"], "--step-v and --cloud: not used with --pose-file"),
])
@pytest.mark.parametrize("spelling", ["--pose-file", "--poses"])
def test_import_grid_with_a_pose_file_refuses_the_grid_options(tmp_path, capsys, given, named, spelling):
    out = tmp_path / "scan.capture.h5"
    rc = main(["hw", "import-grid", str(tmp_path / "rec"), "-o", str(out), spelling, str(tmp_path / "p.txt"),
               *given])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and named in err, err
    assert not out.exists()
