"""The project's own error types: the ones the command line prints as one line (no traceback).

Raise ``InputError`` for bad input (a file, an option, a value): its message names the file or the
option and says what is wrong. ``SetupError`` is for the machine or a device (a missing library, a board
that does not answer): its message says what to install, plug in or check. Anything else that escapes a
command is a bug and keeps its traceback. numpy only; importing this module imports nothing heavy.
"""

from __future__ import annotations


class MillipcdError(Exception):
    """Base of the errors whose message says all a user needs; ``millipcd`` prints it as one line."""


class InputError(MillipcdError, ValueError):
    """Bad input: the message names the file or the option and what is wrong with it."""


class SetupError(MillipcdError, RuntimeError):
    """The machine or a device is not as needed (library missing, board silent); the message says what to do."""


class RunFailed(MillipcdError, RuntimeError):
    """A long run finished with failures it has recorded (rooms of a dataset); the message says which."""


class DeviceError(MillipcdError, OSError):
    """A device link failed (socket, serial port); the message names the address and what to check."""


def plural(n: int, word: str, words: str | None = None) -> str:
    """``plural(1, "frame")`` -> ``"1 frame"``, ``plural(3, "frame")`` -> ``"3 frames"``."""
    return f"{n} {word if n == 1 else (words or word + 's')}"


def read_text(path, what: str = "file") -> str:
    """The UTF-8 text of ``path``; an undecodable or missing file is an InputError naming it."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a folder, expected a {what}")
    if not p.is_file():
        raise InputError(f"{p}: no such {what}")
    data = p.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not a text {what} (byte {e.start} is not UTF-8: {data[e.start:e.start + 1]!r})") from None
