"""``millipcd train``'s options are generated from the training config dataclasses: the parser's defaults
are the dataclasses' (so they cannot drift), every field has an option or says it has none, and the configs
stay plain JSON. No training here (see test_train.py and test_deeppoint.py for runs through the CLI)."""

import dataclasses
import json

import pytest

from millipcd.baselines.deeppoint_config import DeepPointTrainConfig
from millipcd.cli import train as cli_train
from millipcd.cli.main import build_parser
from millipcd.cli.config_options import config_options
from millipcd.train_config import TrainConfig


def _parse(argv):
    return build_parser().parse_args(["train", *argv])


def _actions():
    return _parse([])._config_actions


def _default(f):
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default


@pytest.mark.parametrize("model, cls", list(cli_train.CONFIGS.items()))
def test_every_config_field_says_whether_it_has_an_option(model, cls):
    actions = _actions()
    for f in dataclasses.fields(cls):
        assert "cli" in f.metadata, f"{cls.__name__}.{f.name}: no option(...) metadata"
        assert (f.name in actions) == f.metadata["cli"], f.name


@pytest.mark.parametrize("model, cls", list(cli_train.CONFIGS.items()))
def test_parser_defaults_are_the_dataclass_defaults(model, cls):
    """Each option's default is its field's default (None where the models' defaults differ: then each
    keeps its own), and no option at all gives the dataclass's default config."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    args = _parse(["--model", model])
    for name, action in args._config_actions.items():
        if name not in fields:
            continue
        assert action.config_defaults[model] == _default(fields[name]), name
        default = getattr(args, name)
        assert default == action.default, name
        if default is None:
            others = [d for m, d in action.config_defaults.items() if m != model]
            assert _default(fields[name]) is None or any(d != _default(fields[name]) for d in others), name
        else:
            assert default == _default(fields[name]), name
    options = config_options(args, model, cli_train.CONFIGS, args._config_actions)
    assert cls(**options) == cls()
    json.loads(json.dumps(dataclasses.asdict(cls(**options))))   # saved configs stay plain JSON


def test_given_options_reach_the_config_with_their_types():
    args = _parse(["--preset", "small", "--epochs", "3", "--lr", "2e-3", "--no-augment", "--no-score-predictor",
                   "--freeze", "score", "seed", "--init", "a.pt", "--workers", "2", "--select-by", "l1_chamfer",
                   "--model-option", "input_seeds=8", "--model-option", 'frame="centroid"', "--alpha", "1"])
    cfg = TrainConfig(**config_options(args, "millipcd", cli_train.CONFIGS, args._config_actions))
    assert (cfg.preset, cfg.epochs, cfg.lr, cfg.augment, cfg.use_score) == ("small", 3, 2e-3, False, False)
    assert (cfg.freeze, cfg.init, cfg.num_workers, cfg.select_by) == (("score", "seed"), "a.pt", 2, "l1_chamfer")
    assert cfg.model_options == {"input_seeds": 8, "frame": "centroid"} and cfg.alpha == 1.0
    args = _parse(["--model", "deeppoint", "--lr-d", "3e-4", "--seed", "4"])
    dp = DeepPointTrainConfig(**config_options(args, "deeppoint", cli_train.CONFIGS, args._config_actions))
    assert (dp.lr_d, dp.seed, dp.lr, dp.epochs) == (3e-4, 4, 1e-3, 100)


def test_help_shows_each_models_default(capsys):
    with pytest.raises(SystemExit):
        _parse(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--lr LR millipcd: Adam learning rate; deeppoint: generator learning rate (Adam) (default millipcd 0.0001; deeppoint 0.001)" in text
    assert "--lr-d LR_D discriminator learning rate (default 0.0001)" in text
    assert "deeppoint only (--model deeppoint)" in text and "millipcd only (--model millipcd)" in text


def test_a_model_option_without_a_field_name_is_an_option_error(capsys):
    with pytest.raises(SystemExit) as e:
        _parse(["--model-option", "novalue"])
    assert e.value.code == 2
    assert "argument --model-option: expected FIELD=VALUE, got 'novalue'" in capsys.readouterr().err
