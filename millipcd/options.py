"""The metadata of a config field that the command line turns into an option (``millipcd train --lr``,
``millipcd simulate --rays``): :func:`option` for a field with an option, :data:`NO_OPTION` for one without,
:func:`nested` for a field that is itself a config whose fields have options. The options are built by
:func:`millipcd.cli.config_options.add_config_options`, so that a field's default, type and help live beside the field
only. Pure Python (no imports): library configs of every package may use it."""

from __future__ import annotations


def option(help: str, *, flag: str | None = None, lo: float | None = None, lo_open: bool = False,
           choices=None, metavar: str | None = None, default_help: str | None = None, const=None,
           cli: bool = True) -> dict:
    """Field metadata for the field's command-line option: ``help`` (the default is added to it, or
    ``default_help``), ``flag`` (the option's name when not ``--field-name``; for a bool field that is True
    by default, the ``--no-...`` flag that sets it False), ``lo`` / ``lo_open`` (the lowest value allowed,
    excluded when lo_open), ``choices``, ``metavar``; ``const``: the option is a flag that sets the field to
    this value (a class: an instance of it with its defaults); ``cli=False``: no option."""
    return {"cli": cli, "help": help, "flag": flag, "lo": lo, "lo_open": lo_open, "choices": choices,
            "metavar": metavar, "default_help": default_help, "const": const}


NO_OPTION = {"cli": False}   # a field without a command-line option (only a library caller sets it)


def nested() -> dict:
    """Metadata of a field holding another config (``SimConfig.trace``): its fields' options are the
    command's, named after the inner fields (``--rays``), and set on the field's default."""
    return {"cli": True, "nested": True}
