"""Entry point of ``millipcd``. Each subcommand lives in ``millipcd/cli/<module>.py`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a thin function over library code.
Modules are imported only to build the parser; heavy imports (torch, Sionna) happen inside ``func``, or,
for the options generated from a config whose module imports torch, when that subcommand is parsed
(``Parser.defer``).

Errors: bad input is one line on stderr, ``millipcd SUBCOMMAND: error: MESSAGE``, exit status 1 (2 for
a bad option, as argparse does). Bad input is the project's own errors (``millipcd.errors``), a
ValueError (the library's messages name the file or option) and a file that is missing, exists already,
is a folder or may not be written. Any other exception is a bug and keeps its traceback; ``--debug``
(on every subcommand) shows the traceback of a one-line error too.

A failed command removes the outputs (``-o``, ``--html``) it created that hold nothing: an empty file, a
capture with no frame, folders without a file. A capture with frames stays, for ``simulate`` to resume. A
reader that goes away (``millipcd info --json X | head -1``) ends the command quietly with status 141, as
SIGPIPE would."""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import sys
from pathlib import Path

# Order is the order of ``millipcd --help``; each module registers its subcommand.
COMMAND_MODULES = ["demo", "info", "plot", "image", "room", "simulate", "hw", "dataset", "train", "evaluate",
                   "reconstruct", "view", "study", "specularity"]

# Exceptions printed as one line (their messages name the file or option): see the module docstring.
ONE_LINE_ERRORS = (ValueError, FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError,
                   PermissionError)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: ``PROG: error: MESSAGE (see PROG --help)``. Options whose
    config needs heavy imports (``sim.simulate.SimConfig`` imports torch) are added by ``defer(add)`` when
    this parser first parses or shows its help, so ``millipcd --help`` and the other commands stay light."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def defer(self, add) -> None:
        """Call ``add(self)`` before this parser is first used."""
        self.__dict__.setdefault("_deferred", []).append(add)

    def _add_deferred(self) -> None:
        for add in self.__dict__.pop("_deferred", []):
            add(self)

    def __init__(self, *args, **kwargs):
        from millipcd.cli.config_options import HelpFormatter

        kwargs.setdefault("formatter_class", HelpFormatter)   # hides the old spellings of renamed options
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        self._add_deferred()
        return super().parse_known_args(args, namespace)

    def format_help(self):
        self._add_deferred()
        return super().format_help()

    def format_usage(self):
        self._add_deferred()
        return super().format_usage()


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.values()


def _add_common(parser) -> None:
    """Every parser: ``--debug`` (unless it has one) and ``_prog`` (its full name, for error messages)."""
    if "--debug" not in parser._option_string_actions:
        parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                            help="show the traceback of an error")
    parser.set_defaults(_prog=parser.prog)
    for child in _subparsers(parser):
        _add_common(child)


def build_parser() -> argparse.ArgumentParser:
    from millipcd import __version__

    parser = Parser(
        prog="millipcd",
        description="Dense indoor point clouds from a handheld 60 GHz radar: simulate, image, reconstruct.")
    parser.add_argument("--version", action="version", version=f"millipcd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"millipcd.cli.{name}").register(sub)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    for child in _subparsers(parser):
        _add_common(child)
    return parser


def main(argv: list[str] | None = None) -> int:
    from millipcd.errors import MillipcdError

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    if not sys.stderr.isatty():   # a log, not a terminal: progress as plain lines, no \r or escapes
        from millipcd.progress import use_plain_progress

        use_plain_progress()
    created = _new_outputs(args)
    rc = 1
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()   # a closed pipe shows here, not in the interpreter's exit
        return rc
    except BrokenPipeError:   # the reader went away (``millipcd info --json X | head -1``): stop quietly
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # nothing left to flush at exit
        except (AttributeError, OSError, ValueError):
            pass   # stdout is not a file descriptor (a test's capture)
        rc = 141   # as a process killed by SIGPIPE
        return rc
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        rc = 130
        return rc
    except (MillipcdError, *ONE_LINE_ERRORS) as e:
        if getattr(args, "debug", False):
            raise
        message = " ".join(str(e).split()) or type(e).__name__
        print(f"{getattr(args, '_prog', 'millipcd')}: error: {message}", file=sys.stderr)
        return 1
    finally:
        if rc not in (0, 141):
            _remove_leftovers(created)


OUTPUT_OPTIONS = ("output", "html")   # the namespace attributes that name what a command writes


def _new_outputs(args) -> list[tuple[Path, Path]]:
    """(output, its topmost folder that does not exist yet) for each output option naming a path not there."""
    new = []
    for name in OUTPUT_OPTIONS:
        value = getattr(args, name, None)
        if not isinstance(value, str) or not value:
            continue
        out = Path(value)
        if out.exists():
            continue
        top = out
        while not top.parent.exists() and top.parent != top:
            top = top.parent
        new.append((out, top))
    return new


def _remove_leftovers(created) -> None:
    """After a failed command: remove what it created that holds nothing, an empty file or a capture with no
    frame and then the folders it made that hold no file. A capture with frames stays: simulate resumes it."""
    for out, top in created:
        if out.is_file() and _holds_nothing(out):
            out.unlink()
        if top.is_dir() and not any(p.is_file() or p.is_symlink() for p in top.rglob("*")):
            shutil.rmtree(top)


def _holds_nothing(path: Path) -> bool:
    if path.stat().st_size == 0:
        return True
    if not path.name.endswith((".h5", ".hdf5")):
        return False
    try:
        from millipcd.capture import Capture

        with Capture(path, validate=False) as cap:
            return cap.num_frames == 0
    except ValueError:
        return False


if __name__ == "__main__":
    sys.exit(main())
