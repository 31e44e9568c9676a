"""Progress bars: silent when quiet, a redrawn line on a terminal, a line per few seconds in a log, notes when verbose."""

from __future__ import annotations

import io
import re

import pytest

from rspopt.progress import progress_bar

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)


class FakeClock:
    """Advances by a fixed step on every reading."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_quiet_prints_nothing_but_still_counts():
    log = io.StringIO()
    with progress_bar(10, "sweep", enabled=False, verbose=True, stream=log) as tick:
        for i in range(10):
            tick(note=f"item {i}")
    assert log.getvalue() == "" and tick.count == 10


def test_a_log_gets_one_line_per_few_seconds_and_a_last_line():
    log = io.StringIO()
    with progress_bar(441, "sweeping 21 x 21 blades", stream=log, clock=FakeClock(0.1)) as tick:
        for _ in range(441):
            tick()
    lines = log.getvalue().splitlines()
    times = [float(m.group(1)) for m in (re.search(r"\) (\d+\.\d) s$", ln) for ln in lines[:-1]) if m]
    assert len(times) == len(lines) - 1 >= 5                   # ~44 s of work: a line every 5 s
    assert all(b - a >= 5.0 - 1e-9 for a, b in zip(times, times[1:]))
    assert re.match(r"\[rspopt\] sweeping 21 x 21 blades: \d+/441 \( ?\d+ %\) 5\.\d s$", lines[0])
    assert lines[-1].startswith("[rspopt] sweeping 21 x 21 blades: 441/441 done in ")
    assert "\r" not in log.getvalue()


def test_a_short_count_in_a_log_is_its_last_line_only():
    log = io.StringIO()
    with progress_bar(441, "sweep", stream=log, clock=FakeClock(0.001)) as tick:
        for _ in range(441):
            tick()
    assert log.getvalue().splitlines() == [log.getvalue().strip()] and "441/441 done in" in log.getvalue()


def test_a_terminal_gets_one_redrawn_line_throttled():
    term = Terminal()
    with progress_bar(100, "continuation", stream=term, min_interval_s=1.0, clock=FakeClock(0.1)) as tick:
        for _ in range(100):
            tick()
    out = term.getvalue()
    redraws = out.count("\r[rspopt]")
    assert 5 <= redraws <= 40                                  # throttled: not one per item
    assert re.search(r"continuation \[#{10,14}\.{10,14}\] \d+/100  ?\d+ %", out)   # a bar half way
    assert out.endswith("continuation: 100/100 done in " + out.rsplit(" in ", 1)[1])
    assert "s left" in out


def test_verbose_notes_and_an_interruption_are_reported():
    log = io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        with progress_bar(None, "solve", verbose=True, stream=log, clock=FakeClock(0.5)) as tick:
            tick(note="Ipopt iteration 10")
            tick()
            raise KeyboardInterrupt
    lines = log.getvalue().splitlines()
    assert lines[0] == "[rspopt] solve: Ipopt iteration 10"
    assert lines[-1].startswith("[rspopt] solve: interrupted at 2 in ")
