"""Progress of a long run (a simulation, a sweep) on a terminal: one self-overwriting line on stderr.

Shown only when the stream is a terminal (a log file or a pipe gets nothing), only
once the run has taken :data:`DELAY` seconds (a short run prints nothing), at most
every :data:`INTERVAL` seconds, and erased when the run ends, however it ends.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import IO, Iterator

__all__ = ["TerminalProgress", "terminal_progress", "DELAY", "INTERVAL"]

#: Seconds before the first report: a run shorter than this shows nothing.
DELAY: float = 1.0
#: Least seconds between two reports.
INTERVAL: float = 0.5


class TerminalProgress:
    """A callable ``progress(fraction)`` writing ``"\\r<label>: 42%"`` to ``stream``."""

    def __init__(self, stream: IO[str], label: str, *, delay: float | None = None,
                 interval: float | None = None, clock=time.monotonic) -> None:
        self._stream, self._label = stream, label
        self._delay = DELAY if delay is None else delay
        self._interval = INTERVAL if interval is None else interval
        self._clock = clock
        self._start = clock()
        self._last: float | None = None
        self._width = 0

    def __call__(self, fraction: float) -> None:
        self.show(f"{100.0 * min(max(fraction, 0.0), 1.0):3.0f}%")

    def show(self, status: str, *, force: bool = False) -> None:
        """Write ``"\r<label>: <status>"`` (padded over a longer previous line), timing
        permitting; ``force`` ignores the timing (a change the user should see now)."""
        now = self._clock()
        if not force and (now - self._start < self._delay
                          or (self._last is not None and now - self._last < self._interval)):
            return
        self._last = now
        text = f"{self._label}: {status}"
        self._stream.write("\r" + text.ljust(self._width))
        self._width = max(self._width, len(text))
        self._stream.flush()

    @property
    def shown(self) -> bool:
        return self._last is not None

    def clear(self) -> None:
        """Erase the line, if anything was written."""
        if self.shown:
            self._stream.write("\r" + " " * self._width + "\r")
            self._stream.flush()


@contextmanager
def terminal_progress(label: str, *, quiet: bool = False, stream: IO[str] | None = None,
                      **timing) -> Iterator[TerminalProgress | None]:
    """A :class:`TerminalProgress` on ``stream`` (default ``sys.stderr``) when it is a
    terminal and not ``quiet``, else None; its line is erased on the way out."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if quiet or not (callable(isatty) and isatty()):
        yield None
        return
    progress = TerminalProgress(stream, label, **timing)
    try:
        yield progress
    finally:
        progress.clear()
