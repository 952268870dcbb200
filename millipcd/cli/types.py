"""argparse ``type=`` callables that check: a zero, negative or out-of-range number is an error naming
the option (argparse adds it: ``argument --fps: must be > 0, got '0'``), never a silent default."""

from __future__ import annotations

import argparse
import json
import math


def _number(kind, lo=None, hi=None, lo_open=False, hi_open=False):
    word = "an integer" if kind is int else "a number"

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {word}, got {text!r}") from None
        if kind is float and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '>='} {lo:g}, got {text!r}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '<='} {hi:g}, got {text!r}")
        return v

    parse.__name__ = f"{kind.__name__}_in_range"  # argparse names the type in "invalid ... value" messages
    return parse


positive_int = _number(int, 1)                   # >= 1
nonneg_int = _number(int, 0)                     # >= 0
positive_float = _number(float, 0, lo_open=True)  # > 0
nonneg_float = _number(float, 0)                 # >= 0
finite_float = _number(float)                    # any finite number
fraction = _number(float, 0, 1)                  # [0, 1]
open_fraction = _number(float, 0, 1, lo_open=True, hi_open=True)   # (0, 1)


def int_in(lo: int, hi: int | None = None):
    """An integer in [lo, hi]."""
    return _number(int, lo, hi)


def float_in(lo: float, hi: float | None = None, lo_open: bool = False):
    return _number(float, lo, hi, lo_open=lo_open)


def frame_slice(text: str) -> str:
    """``A:B`` with integers, either may be empty or negative (Python slice): checked, returned as given."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected A:B (Python slice of frame indices), got {text!r}")
    for part in parts:
        if part.strip():
            try:
                int(part)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected A:B with integers, got {text!r}") from None
    return text


def ratio(n: int):
    """``8:1:1``-style counts (``n`` of them, integers >= 0, not all zero) -> tuple of ints."""
    def parse(text: str) -> tuple[int, ...]:
        parts = text.split(":")
        try:
            counts = tuple(int(x) for x in parts)
        except ValueError:
            counts = ()
        if len(counts) != n or min(counts) < 0 or sum(counts) == 0:
            example = ":".join(["8", "1", "1"][:n]) if n == 3 else ":".join(["1"] * n)
            raise argparse.ArgumentTypeError(f"expected {n} counts >= 0 such as {example}, got {text!r}")
        return counts

    parse.__name__ = "ratio"
    return parse


# --- options generated from config dataclasses ------------------------------------------------------------

GIVEN = "_config_given"   # namespace attribute: the config fields given on the command line


def _field_type(hint):
    """``int``, ``float``, ``str``, ``bool``, ``tuple`` or ``dict`` of a field's annotation (``X | None``: X)."""
    import types
    import typing

    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    return typing.get_origin(hint) or hint


def _field_default(f):
    import dataclasses

    return f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default


class ConfigOption(argparse.Action):
    """The option of a config field: stores the value and records the field as given (``GIVEN``), so that a
    value equal to the default still counts as given. ``config_defaults``: {model: its config's default}."""

    def __init__(self, option_strings, dest, kind=None, config_defaults=None, **kwargs):
        self.kind, self.config_defaults = kind, config_defaults or {}
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if self.kind is bool:
            value = self.const
        elif self.kind is tuple:
            value = tuple(values)
        elif self.kind is dict:
            key, sep, text = values.partition("=")
            if not sep or not key:
                raise argparse.ArgumentError(self, f"expected FIELD=VALUE, got {values!r}")
            try:
                parsed = json.loads(text)
            except json.JSONDecodeError:
                parsed = text   # a bare word that is not JSON is taken as a string
            value = {**(getattr(namespace, self.dest, None) or {}), key: parsed}
        else:
            value = values
        setattr(namespace, self.dest, value)
        setattr(namespace, GIVEN, set(getattr(namespace, GIVEN, ())) | {self.dest})


def add_config_options(parser, configs: dict, shared_title: str | None = None) -> dict:
    """Add an option for each field of the config dataclasses ``configs`` ({model name: config class})
    whose metadata is ``millipcd.train_config.option(...)`` with ``cli`` true: ``--field-name`` (or the
    metadata's ``flag``), its type from the annotation (numbers checked against ``lo``; a bool field that is
    True by default is a ``--no-...`` flag; a tuple takes one or more values; a dict is repeatable
    ``FIELD=JSON``), its help with the default appended. Fields that all models share go to ``parser``
    (default: theirs when they agree, else None and the help names each), the others to a group per model.
    Returns {field name: action}; with :func:`config_options` the values given for one model."""
    import dataclasses
    import typing

    by_name: dict[str, list] = {}
    for model, cls in configs.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.metadata.get("cli"):
                by_name.setdefault(f.name, []).append((model, f, _field_type(hints[f.name])))
    shared = parser.add_argument_group(shared_title) if shared_title else parser
    groups = {(m,): parser.add_argument_group(f"{m} only (--model {m})") for m in configs
              if any([o[0] for o in owners] == [m] for owners in by_name.values())}
    actions = {}
    for name, owners in by_name.items():
        models = [m for m, _, _ in owners]
        _, f, kind = owners[0]
        meta = f.metadata
        defaults = {m: _field_default(g) for m, g, _ in owners}
        values = list(defaults.values())
        default = values[0] if all(v == values[0] for v in values) else None
        if len(owners) == len(configs):
            target = shared
        else:
            key = tuple(models)
            if key not in groups:
                groups[key] = parser.add_argument_group(f"{' and '.join(models)} only (--model {' or '.join(models)})")
            target = groups[key]
        helps = {m: g.metadata["help"] for m, g, _ in owners}
        text = meta["help"] if len(set(helps.values())) == 1 else "; ".join(f"{m}: {h}" for m, h in helps.items())
        shown = {m: (g.metadata["default_help"] or _show(_field_default(g))) for m, g, _ in owners}
        if kind is bool or set(shown.values()) == {None}:
            pass   # a flag, or nothing by default
        elif len(set(shown.values())) == 1:
            text += f" (default {next(iter(shown.values()))})"
        else:
            text += " (default " + "; ".join(f"{m} {s}" for m, s in shown.items()) + ")"
        flag = meta["flag"] or "--" + name.replace("_", "-")
        metavar = meta["metavar"] or flag[2:].upper().replace("-", "_")
        kw = dict(dest=name, default=default, help=text, kind=kind, config_defaults=defaults, action=ConfigOption)
        if kind is bool:
            kw.update(nargs=0, const=not default)
        elif kind in (int, float):
            kw.update(type=_number(kind, meta["lo"], lo_open=meta["lo_open"]) if meta["lo"] is not None else
                      _number(kind), metavar=metavar)
        elif kind is str:
            kw.update(type=str, choices=meta["choices"], metavar=None if meta["choices"] else metavar)
        elif kind is tuple:
            kw.update(nargs="+", choices=meta["choices"], metavar=meta["metavar"])
        elif kind is dict:
            kw.update(metavar=meta["metavar"] or "FIELD=JSON")
        else:
            raise TypeError(f"{name}: no command-line option for a field of type {kind}")
        actions[name] = target.add_argument(flag, **kw)
    return actions


def _show(value) -> str | None:
    """A default as the help shows it; None: nothing to show (no value, an empty collection)."""
    if value is None or (isinstance(value, (tuple, list, dict)) and not value):
        return None
    return f"{value:g}" if isinstance(value, float) else str(value)


def config_options(args, model: str, configs: dict, actions: dict) -> dict:
    """The values of ``model``'s config fields on ``args``: each given one, and each whose parser default is
    not None (the config's own default: tests compare the two). A field given on the command line that
    ``model``'s config lacks is a one-line ValueError: ``--alpha applies to --model millipcd only``."""
    import dataclasses

    mine = {f.name for f in dataclasses.fields(configs[model])}
    given = set(getattr(args, GIVEN, ()))
    wrong = [name for name in actions if name in given and name not in mine]
    if wrong:
        owners = sorted({m for name in wrong for m in actions[name].config_defaults})
        flags = " and ".join(actions[name].option_strings[-1] for name in wrong)
        raise ValueError(f"{flags} {'applies' if len(wrong) == 1 else 'apply'} to --model {' or '.join(owners)} only")
    return {name: getattr(args, name) for name in actions
            if name in mine and (name in given or getattr(args, name) is not None)}


def given_config_options(args) -> set:
    """The config fields given on the command line."""
    return set(getattr(args, GIVEN, ()))


# --- torch devices -----------------------------------------------------------------------------------------

CUDA_WHEELS = "https://pytorch.org/get-started/locally/"   # the pip command of each CUDA build of torch


def torch_device(text: str) -> str:
    """``--device``: ``cpu`` (torch is not imported), or a device this torch can use (``cuda``, ``cuda:1``,
    ``mps``), checked once when the command line is read; anything else is an error naming the device and
    what to install or check."""
    if text == "cpu":
        return text
    import torch

    try:
        dev = torch.device(text)
    except RuntimeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a torch device (cpu, cuda, cuda:N or mps)") from None
    if dev.type == "cuda":
        if torch.version.cuda is None:
            raise argparse.ArgumentTypeError(
                f"{text}: this torch {torch.__version__} is a CPU-only build; for a GPU install a CUDA build of torch "
                f"({CUDA_WHEELS} gives the pip command for your CUDA version) or use --device cpu")
        n = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if n == 0:
            raise argparse.ArgumentTypeError(f"{text}: torch {torch.__version__} (CUDA {torch.version.cuda}) sees no "
                                             "CUDA GPU (check nvidia-smi and CUDA_VISIBLE_DEVICES) or use --device cpu")
        if dev.index is not None and dev.index >= n:
            names = "cuda:0" if n == 1 else f"cuda:0..cuda:{n - 1}"
            raise argparse.ArgumentTypeError(f"{text}: there {'is' if n == 1 else 'are'} only {n} CUDA "
                                             f"device{'s' if n != 1 else ''} ({names})")
    elif dev.type == "mps" and not torch.backends.mps.is_available():
        raise argparse.ArgumentTypeError(f"{text}: this torch {torch.__version__} has no usable MPS (Apple GPU) "
                                         "backend")
    elif dev.type not in ("cuda", "mps", "cpu"):
        raise argparse.ArgumentTypeError(f"{text}: device type {dev.type!r} is not supported "
                                         "(cpu, cuda, cuda:N or mps)")
    return text
