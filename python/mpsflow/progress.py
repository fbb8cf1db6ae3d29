"""Progress bars: tqdm's bar in a terminal; where stderr is not a terminal (a log file, CI, a
notebook's captured output) a plain line every :data:`LOG_INTERVAL` seconds instead, so that a log
holds a few lines per run rather than one redraw per update, and printed results never run into a
half-drawn bar."""

from __future__ import annotations

import re
import sys
from typing import Any, TextIO

LOG_INTERVAL = 10.0
"""Seconds between the lines of a progress bar written to something other than a terminal."""

_ESCAPE = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


class _Lines:
    """A file for tqdm that turns each redraw ("\\r" + text, cursor moves) into one whole line."""

    def __init__(self, out: TextIO) -> None:
        self.out = out

    def write(self, text: str) -> int:
        for part in _ESCAPE.sub("", text).replace("\r", "\n").split("\n"):
            if part.strip():
                self.out.write(part.rstrip() + "\n")
        return len(text)

    def flush(self) -> None:
        self.out.flush()


def interactive(stream: Any = None) -> bool:
    """Whether ``stream`` (default: stderr, where the bars go) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def bar(total: float, unit: str, desc: str, **options: Any) -> Any:
    """A tqdm progress bar over ``total`` ``unit``s: the usual bar in a terminal, else a line every
    :data:`LOG_INTERVAL` seconds (and one at the end)."""
    from tqdm.auto import tqdm

    if interactive():
        return tqdm(total=total, unit=unit, desc=desc, **options)
    options.pop("position", None)
    return tqdm(
        total=total, unit=unit, desc=desc, file=_Lines(sys.stderr), mininterval=LOG_INTERVAL, maxinterval=LOG_INTERVAL, ncols=100, **options
    )
