"""Command-line options generated from config dataclasses (``millipcd train``, ``simulate``, ``dataset``,
``study``): each field whose metadata is :func:`millipcd.options.option` gets ``--field-name`` with the
field's default, type and help, so that a default lives beside its field only; :func:`config_from_args`
turns the parsed options back into the config. Also :func:`hidden_alias`, an old spelling of an option that
still works but is not in ``--help``."""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json

from millipcd.cli.types import _number

GIVEN = "_config_given"   # namespace attribute: the config fields given on the command line


def _field_type(hint):
    """``int``, ``float``, ``str``, ``bool``, ``tuple``, ``dict`` or a dataclass of a field's annotation
    (``X | None``: X)."""
    import types
    import typing

    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    return typing.get_origin(hint) or hint


def _tuple_items(hint) -> tuple[int | str, type | None]:
    """nargs and item type of a tuple field's option: ``tuple[float, float]`` -> (2, float); a tuple of one
    type repeated (``tuple[str, ...]``) or unannotated items -> ("+", the type or None)."""
    import types
    import typing

    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis:
        return "+", args[0] if args[0] in (int, float, str) else None
    if args and len(set(args)) == 1 and args[0] in (int, float, str):
        return len(args), args[0]
    return "+", None


def _field_default(f):
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default


def config_fields(cls, prefix: str = "", base=None):
    """(dest, field, kind, default) of every field of ``cls`` with an option. A :func:`millipcd.options.nested`
    field's own fields come with a dotted dest (``trace.rays``) and the defaults of the field's default."""
    import typing

    hints = typing.get_type_hints(cls)
    _ITEMS.update({f: _tuple_items(hints[f.name]) for f in dataclasses.fields(cls)
                   if _field_type(hints[f.name]) is tuple})
    for f in dataclasses.fields(cls):
        default = getattr(base, f.name) if base is not None else _field_default(f)
        if f.metadata.get("nested"):
            yield from config_fields(_field_type(hints[f.name]), f"{prefix}{f.name}.", default)
        elif f.metadata.get("cli"):
            yield prefix + f.name, f, _field_type(hints[f.name]), default


_ITEMS: dict = {}   # a tuple field (dataclasses.Field) -> nargs and item type of its option (config_fields)


class ConfigOption(argparse.Action):
    """The option of a config field: stores the value and records the field as given (``GIVEN``), so that a
    value equal to the default still counts as given. ``config_defaults``: {model: its config's default}."""

    def __init__(self, option_strings, dest, kind=None, config_defaults=None, **kwargs):
        self.kind, self.config_defaults = kind, config_defaults or {}
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if self.nargs == 0:
            value = copy.deepcopy(self.const)   # a flag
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


def add_config_options(parser, configs, title: str | None = None, *, types: dict | None = None,
                       only=None, unset: str | None = None) -> dict:
    """Add an option for each field of the config dataclasses ``configs`` (one class, or {model name: class})
    whose metadata is ``millipcd.options.option(...)`` with ``cli`` true: ``--field-name`` (or the metadata's
    ``flag``), its type from the annotation (numbers checked against ``lo``; a bool field that is True by
    default is a ``--no-...`` flag; a field with ``const`` a flag that sets it; a tuple takes one or more
    values; a dict is repeatable ``FIELD=JSON``), its help with the default appended.

    ``types``: {dest: argparse type} where the command parses a field its own way (bounds, torch devices,
    ``8:1:1``); a type's ``hi`` is shown as "at most", its ``show`` formats the default. ``only``: the dests
    to add (default all). ``unset``: every option's parser default is None (the field keeps the config's own
    value, or the caller's) and the help says ``(default: UNSET)``, ``{default}`` in it the field's default.
    Fields that all models share go to the group ``title`` (default: theirs when they agree, else None and
    the help names each), the others to a group per model. Returns {dest: action}; with
    :func:`config_options` or :func:`config_from_args` the values given."""
    if isinstance(configs, type):
        configs = {configs.__name__: configs}
    types = types or {}
    by_dest: dict[str, list] = {}
    for model, cls in configs.items():
        for dest, f, kind, default in config_fields(cls):
            if only is None or dest in only:
                by_dest.setdefault(dest, []).append((model, f, kind, default))
    shared = parser.add_argument_group(title) if title else parser
    groups = {(m,): parser.add_argument_group(f"{m} only (--model {m})") for m in configs
              if any([o[0] for o in owners] == [m] for owners in by_dest.values())}
    actions = {}
    for dest, owners in by_dest.items():
        models = [m for m, *_ in owners]
        _, f, kind, _ = owners[0]
        meta = f.metadata
        defaults = {m: d for m, _, _, d in owners}
        values = list(defaults.values())
        default = values[0] if all(v == values[0] for v in values) else None
        if len(owners) == len(configs):
            target = shared
        else:
            key = tuple(models)
            if key not in groups:
                groups[key] = parser.add_argument_group(f"{' and '.join(models)} only (--model {' or '.join(models)})")
            target = groups[key]
        parse = types.get(dest)
        helps = {m: g.metadata["help"] for m, g, _, _ in owners}
        text = meta["help"] if len(set(helps.values())) == 1 else "; ".join(f"{m}: {h}" for m, h in helps.items())
        show = getattr(parse, "show", _show)
        shown = {m: (g.metadata.get("default_help") or show(d)) for m, g, _, d in owners}
        flag_like = kind is bool or meta.get("const") is not None
        hi = getattr(parse, "hi", None)
        bound = "" if hi is None else f", at most {hi:,}" if isinstance(hi, int) else f", at most {hi:g}"
        if unset is not None:
            text += f" (default: {unset.format(default=next(iter(shown.values())))}{bound})"
        elif flag_like or set(shown.values()) == {None}:
            text += f" ({bound[2:]})" if bound else ""   # a flag, or nothing by default
        elif len(set(shown.values())) == 1:
            text += f" (default {next(iter(shown.values()))}{bound})"
        else:
            text += " (default " + "; ".join(f"{m} {s}" for m, s in shown.items()) + ")"
        flag = meta.get("flag") or "--" + f.name.replace("_", "-")
        metavar = meta.get("metavar") or flag[2:].upper().replace("-", "_")
        kw = dict(dest=dest, default=None if unset is not None else default, help=text, kind=kind,
                  config_defaults=defaults, action=ConfigOption)
        if meta.get("const") is not None:
            const = meta["const"]
            kw.update(nargs=0, const=const() if isinstance(const, type) else const)
        elif kind is bool:
            kw.update(nargs=0, const=not default)
        elif parse is not None:
            kw.update(type=parse, metavar=metavar)
        elif kind in (int, float):
            kw.update(type=_number(kind, meta["lo"], lo_open=meta["lo_open"]) if meta["lo"] is not None else
                      _number(kind), metavar=metavar)
        elif kind is str:
            kw.update(type=str, choices=meta["choices"], metavar=None if meta["choices"] else metavar)
        elif kind is tuple:
            nargs, item = _ITEMS.get(f, ("+", None))
            kw.update(nargs=nargs, choices=meta["choices"], metavar=meta["metavar"], **({"type": item} if item else {}))
        elif kind is dict:
            kw.update(metavar=meta["metavar"] or "FIELD=JSON")
        else:
            raise TypeError(f"{dest}: no command-line option for a field of type {kind}")
        actions[dest] = target.add_argument(flag, **kw)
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
    mine = {dest for dest, *_ in config_fields(configs[model])}
    given = set(getattr(args, GIVEN, ()))
    wrong = [name for name in actions if name in given and name not in mine]
    if wrong:
        owners = sorted({m for name in wrong for m in actions[name].config_defaults})
        flags = " and ".join(actions[name].option_strings[-1] for name in wrong)
        raise ValueError(f"{flags} {'applies' if len(wrong) == 1 else 'apply'} to --model {' or '.join(owners)} only")
    return {name: getattr(args, name) for name in actions
            if name in mine and (name in given or getattr(args, name) is not None)}


def config_from_args(args, cls, actions: dict, **fields):
    """``cls`` made of the options' values (:func:`config_options`) and ``fields``; a dotted dest sets the field
    of the nested config's default (``trace.rays``: ``dataclasses.replace(TraceOptions(), rays=...)``)."""
    values = config_options(args, cls.__name__, {cls.__name__: cls}, actions)
    return build_config(cls, {**values, **fields})


def build_config(cls, values: dict):
    """``cls(**values)``, a dotted name set on the default of its nested config."""
    top, inner = _split(values)
    defaults = {f.name: f for f in dataclasses.fields(cls)}
    for name, sub in inner.items():
        top[name] = _replace(top.get(name, _field_default(defaults[name])), sub)
    return cls(**top)


def _replace(obj, values: dict):
    top, inner = _split(values)
    for name, sub in inner.items():
        top[name] = _replace(top.get(name, getattr(obj, name)), sub)
    return dataclasses.replace(obj, **top)


def _split(values: dict) -> tuple[dict, dict]:
    top, inner = {}, {}
    for key, value in values.items():
        head, dot, rest = key.partition(".")
        if dot:
            inner.setdefault(head, {})[rest] = value
        else:
            top[key] = value
    return top, inner


def given_config_options(args) -> set:
    """The config fields given on the command line."""
    return set(getattr(args, GIVEN, ()))


def hidden_alias(parser, old: str, new: str) -> None:
    """``old`` (an earlier spelling of the option ``new``) is a second name of the same option: it still works,
    with the same meaning, and :class:`HelpFormatter` leaves it out of ``--help``."""
    if old in parser._option_string_actions:
        raise ValueError(f"{parser.prog}: {old} is an option already")
    action = parser._option_string_actions[new]
    action.option_strings.append(old)
    action.hidden_aliases = (*getattr(action, "hidden_aliases", ()), old)
    parser._option_string_actions[old] = action


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help without the hidden aliases of an option (:func:`hidden_alias`)."""

    def _format_action_invocation(self, action):
        hidden = getattr(action, "hidden_aliases", ())
        if hidden:
            action = copy.copy(action)
            action.option_strings = [o for o in action.option_strings if o not in hidden]
        return super()._format_action_invocation(action)
