"""Progress bars that suit where they go: tqdm's bar on a terminal, plain lines in a log.

tqdm redraws its bar with ``\\r`` and cursor escapes, which a piped or redirected log keeps as one
unreadable line. ``use_plain_progress()`` (the command line calls it when stderr is not a terminal)
makes every tqdm bar created afterwards write one plain line per update, at most every ``interval``
seconds, plus a final line: ``imaging (frame):  40%|...| 300/750 [00:09<00:13, 33.1frame/s]``.
"""

from __future__ import annotations

import re

_ESCAPES = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


class _Lines:
    """A stream wrapper that drops carriage returns, cursor escapes and blank writes."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, s: str):
        s = _ESCAPES.sub("", str(s)).replace("\r", "")
        if s.strip():
            self.stream.write(s if s.endswith("\n") else s + "\n")

    def flush(self):
        self.stream.flush()

    def isatty(self) -> bool:
        return False


def plain_tqdm(base, interval: float = 10.0):
    """A subclass of the tqdm class ``base`` that writes plain lines (module docstring)."""

    class PlainTqdm(base):
        def __init__(self, *args, **kw):
            import sys

            kw["file"] = _Lines(kw.get("file") or sys.stderr)
            kw.setdefault("mininterval", interval)
            kw["dynamic_ncols"] = False
            kw.setdefault("ascii", True)
            super().__init__(*args, **kw)

        def display(self, msg=None, pos=None):
            # msg '' is tqdm clearing a bar that does not stay (leave=False): a log keeps its last state
            self.fp.write(self.__str__() if not msg else msg)
            return True

    PlainTqdm.__name__ = PlainTqdm.__qualname__ = f"Plain{base.__name__}"
    return PlainTqdm


def use_plain_progress(interval: float = 10.0) -> None:
    """Every tqdm bar made from now on (``from tqdm import tqdm``, ``tqdm.auto``) writes plain lines."""
    import tqdm
    import tqdm.auto
    import tqdm.std

    if getattr(tqdm.tqdm, "_plain", False):
        return
    cls = plain_tqdm(tqdm.std.tqdm, interval)
    cls._plain = True
    tqdm.tqdm = tqdm.std.tqdm = tqdm.auto.tqdm = cls
