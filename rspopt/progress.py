"""Progress on stderr for sweeps, continuations and long solves.

One context manager, :func:`progress_bar`, yields a ``tick`` to call once per finished item. What
it prints depends on where stderr goes and on the command line's ``--quiet`` / ``--verbose``:

- ``enabled=False`` (``--quiet``): nothing at all.
- a terminal: one line redrawn in place, ``label [#####.....] 220/441  50%  1.2 s, ~1.2 s left``,
  at most every ``min_interval_s``, and a last line with the total time.
- a file or a pipe (CI logs): a line at every tenth of the way and a last line, so a log shows
  progress without thousands of lines.
- ``verbose=True`` (``--verbose``): also every ``note`` passed to ``tick``, one line each.

Example
-------
>>> import io
>>> log = io.StringIO()
>>> with progress_bar(4, "sweeping K x D", stream=log) as tick:
...     for _ in range(4):
...         tick()
>>> log.getvalue().splitlines()[-1].split(" in ")[0]
'[rspopt] sweeping K x D: 4/4 done'
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

__all__ = ["progress_bar", "Ticker"]

_PREFIX = "[rspopt] "


class Ticker:
    """The ``tick`` of :func:`progress_bar`: call ``tick()`` or ``tick(n, note="...")`` per item.

    Attributes
    ----------
    count:
        Items finished so far.
    total:
        Items expected (``None`` when unknown: a counter without percentage).
    """

    def __init__(self, total: int | None, label: str, *, enabled: bool, verbose: bool, stream: TextIO,
                 min_interval_s: float, clock: Callable[[], float]) -> None:
        self.total = total if total is None or total > 0 else None
        self.label = label
        self.count = 0
        self._enabled = enabled
        self._verbose = verbose
        self._stream = stream
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self._min_interval_s = min_interval_s
        self._clock = clock
        self._t0 = clock()
        self._last_draw = -float("inf")
        self._next_tenth = 1
        self._drawn = False

    @property
    def elapsed_s(self) -> float:
        """Seconds since the bar was opened."""
        return self._clock() - self._t0

    def __call__(self, n: int = 1, note: str | None = None) -> None:
        """Record ``n`` more finished items; ``note`` is printed in verbose mode."""
        self.count += n
        if not self._enabled:
            return
        if note and self._verbose:
            self._clear()
            self._stream.write(f"{_PREFIX}{self.label}: {note}\n")
            self._drawn = False
        if self._tty:
            now = self._clock()
            if now - self._last_draw >= self._min_interval_s:
                self._last_draw = now
                self._stream.write("\r" + self._bar_line())
                self._drawn = True
        elif self.total is not None:
            while self._next_tenth <= 9 and self.count * 10 >= self._next_tenth * self.total:
                self._stream.write(f"{_PREFIX}{self.label}: {self._counts()} {self.elapsed_s:.1f} s\n")
                self._next_tenth += 1
        self._stream.flush()

    def _counts(self) -> str:
        if self.total is None:
            return f"{self.count}"
        return f"{self.count}/{self.total} ({100 * self.count / self.total:3.0f} %)"

    def _bar_line(self, width: int = 24) -> str:
        t = self.elapsed_s
        if self.total is None:
            return f"{_PREFIX}{self.label}: {self.count}  {t:.1f} s"
        frac = min(1.0, self.count / self.total)
        filled = int(round(frac * width))
        left = f", ~{t * (1 - frac) / frac:.1f} s left" if 0 < frac < 1 else ""
        return (f"{_PREFIX}{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                f"{self.count}/{self.total} {100 * frac:3.0f} %  {t:.1f} s{left}")

    def _clear(self) -> None:
        if self._tty and self._drawn:
            self._stream.write("\r\x1b[K")

    def _finish(self, interrupted: bool) -> None:
        if not self._enabled:
            return
        self._clear()
        what = "interrupted at" if interrupted else "done"
        counts = f"{self.count}" if self.total is None else f"{self.count}/{self.total}"
        if interrupted or self.total is None:
            line = f"{_PREFIX}{self.label}: {what} {counts} in {self.elapsed_s:.1f} s"
        else:
            line = f"{_PREFIX}{self.label}: {counts} {what} in {self.elapsed_s:.1f} s"
        self._stream.write(line + "\n")
        self._stream.flush()


@contextmanager
def progress_bar(
    total: int | None,
    label: str,
    *,
    enabled: bool = True,
    verbose: bool = False,
    stream: TextIO | None = None,
    min_interval_s: float = 0.2,
    clock: Callable[[], float] = time.monotonic,
) -> Iterator[Ticker]:
    """Show progress of ``total`` items on stderr while the block runs.

    Parameters
    ----------
    total:
        Number of items (``None`` if unknown).
    label:
        What is being done, e.g. ``"sweeping 21 x 21 blades"``.
    enabled:
        False for ``--quiet``: print nothing.
    verbose:
        True for ``--verbose``: also print every ``note`` given to ``tick``.
    stream:
        Where to write (default ``sys.stderr``, looked up when the bar opens).
    min_interval_s:
        Least time between two redraws on a terminal.
    clock:
        Time source in seconds (injectable for tests).

    Yields
    ------
    Ticker
        Call it once per finished item. On leaving the block a last line gives the count and
        the time, and says "interrupted" when the block raised (the exception propagates).
    """
    ticker = Ticker(total, label, enabled=enabled, verbose=verbose, stream=stream or sys.stderr,
                    min_interval_s=min_interval_s, clock=clock)
    try:
        yield ticker
    except BaseException:
        ticker._finish(interrupted=True)
        raise
    ticker._finish(interrupted=False)
