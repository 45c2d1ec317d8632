"""What a run tells its user while it runs: the phases and the stepping progress.

One reporter, :class:`Progress`, serves ``fomuav sim``, ``fomuav compare`` and ``fomuav run``.
It writes to a stream (stderr by default, so that stdout keeps only the run's summary) and
adapts to what the stream is:

- **a terminal** (``isatty()``): one live line, redrawn at most every ``redraw_s`` wall seconds::

      example2/ftag stepping [#########.....................]  31.2 %  t 18.7/60.0 s  3.1x real time  ETA 13 s

  Phases (``starting 13 processes``, ``stepping``, ``writing plots``, ...) each get a line of their
  own above it.
- **anything else** (a file, a pipe, CI): plain log lines, each stamped with the wall time since
  the reporter was made; the stepping progress every ``every_pct`` percent or every ``every_s``
  wall seconds, whichever comes first, and at the end::

      [   2.3 s] example2/ftag (lockstep): stepping 600 steps of 0.01 s (6 s simulated)
      [   4.1 s] example2/ftag (lockstep): 30 % t 1.8/6.0 s  1.0x real time  ETA 4 s

- **quiet**: nothing at all (``--quiet``).

While the processes of ``fomuav run`` start, :meth:`Progress.waiting` says how many are up and
which are awaited (live on a terminal; a line every ``every_s`` off it).

The real-time factor is simulated time over wall time since the first progress report of the
stepping phase (start-up excluded); the ETA is the remaining simulated time at that factor.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress"]


def _duration(s: float) -> str:
    """``"13 s"``, ``"2 min 05 s"`` (wall time for the ETA)."""
    s = max(0.0, s)
    if s < 100:
        return f"{s:.0f} s"
    m, sec = divmod(int(round(s)), 60)
    return f"{m} min {sec:02d} s"


class Progress:
    """Phases and stepping progress of one run, on a terminal or in a log (see the module doc).

    Args:
        label: what runs, e.g. ``"example2/ftag"``; starts every line.
        dt: control step, s (simulated time of step ``k`` is ``k * dt``).
        stream: where to write (default ``sys.stderr``, looked up at each write).
        quiet: write nothing.
        tty: force terminal (True) or log (False) output; default ``stream.isatty()``.
        every_pct: off a terminal, a progress line at least every this many percent.
        every_s: off a terminal, a progress line at least every this many wall seconds.
        redraw_s: on a terminal, the live line is redrawn at most this often, wall s.
        clock: wall clock, s (``time.monotonic``; tests pass their own).

    Calling the reporter as ``progress(k, steps)`` is the simulator's ``ProgressFn``.
    """

    def __init__(
        self,
        label: str,
        dt: float,
        *,
        stream: TextIO | None = None,
        quiet: bool = False,
        tty: bool | None = None,
        every_pct: float = 10.0,
        every_s: float = 10.0,
        redraw_s: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
        width: int = 30,
    ):
        self.label, self.dt = label, float(dt)
        self._stream = stream
        self.quiet = quiet
        self._tty = tty
        self.every_pct, self.every_s, self.redraw_s = every_pct, every_s, redraw_s
        self.clock = clock
        self.width = width
        self._t0 = clock()
        self._step0: tuple[int, float] | None = None  # (k, wall) of the first stepping report
        self._last_line = -math.inf  # wall time of the last progress line / redraw
        self._last_pct = -math.inf
        self._live = False  # a live line is on the terminal
        self._wait_since: float | None = None  # start of the start-up wait (waiting())
        self._last_wait = -math.inf
        self._finished = False

    # ------------------------------------------------------------------ output

    @property
    def stream(self) -> TextIO:
        """The stream written to."""
        return self._stream if self._stream is not None else sys.stderr

    @property
    def tty(self) -> bool:
        """True when the live line is drawn (the stream is a terminal, or forced)."""
        if self._tty is not None:
            return self._tty
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe must not end the run
            pass

    def _clear_live(self) -> None:
        if self._live:
            self._write("\r\x1b[K")
            self._live = False

    def _line(self, text: str) -> None:
        self._clear_live()
        self._write(f"[{self.clock() - self._t0:7.1f} s] {self.label}: {text}\n")

    # ------------------------------------------------------------------ phases

    def phase(self, text: str) -> None:
        """Announce a phase (``"starting 13 processes"``, ``"writing plots"``): one line."""
        if not self.quiet:
            self._line(text)

    def waiting(self, status: str, waiting_for: list[str]) -> None:
        """Start-up: ``status`` (e.g. ``"2/12 zenoh processes up"``), ``waiting_for`` names what is
        awaited. A live line on a terminal; off it a line every ``every_s`` wall seconds."""
        if self.quiet:
            return
        now = self.clock()
        if self._wait_since is None:
            self._wait_since, self._last_wait = now, now
        names = ", ".join(waiting_for[:4]) + (f" and {len(waiting_for) - 4} more" if len(waiting_for) > 4 else "")
        text = f"{status} after {now - self._wait_since:.0f} s" + (f", waiting for {names}" if names else "")
        if self.tty:
            if now - self._last_line >= self.redraw_s:
                self._write(f"\r\x1b[K{self.label} starting: {text}")
                self._live, self._last_line = True, now
        elif now - self._last_wait >= self.every_s:
            self._line(f"still starting: {text}")
            self._last_wait = now

    def stepping(self, steps: int) -> None:
        """Announce the stepping phase of ``steps`` control steps."""
        self._step0, self._finished = None, False
        self._last_line, self._last_pct = -math.inf, -math.inf
        self.phase(f"stepping {steps} steps of {self.dt:g} s ({steps * self.dt:g} s simulated)")

    # ------------------------------------------------------------------ stepping

    def rate(self, k: int) -> float:
        """Real-time factor since the first stepping report (NaN before two reports)."""
        if self._step0 is None:
            return math.nan
        k0, w0 = self._step0
        wall = self.clock() - w0
        return (k - k0) * self.dt / wall if wall > 0 and k > k0 else math.nan

    def __call__(self, k: int, steps: int) -> None:
        """Step ``k`` of ``steps`` reached."""
        if self.quiet or steps <= 0 or self._finished:
            return
        now = self.clock()
        first = self._step0 is None
        if first:
            self._step0 = (k, now)
            self._last_pct, self._last_line = 0.0, now  # the stepping phase line stands for 0 %
        k = min(max(k, 0), steps)
        pct = 100.0 * k / steps
        rtf = self.rate(k)
        eta = (steps - k) * self.dt / rtf if rtf > 0 else math.nan
        done = k >= steps
        tail = (
            f"t {k * self.dt:.1f}/{steps * self.dt:.1f} s  "
            + (f"{rtf:.1f}x real time  " if math.isfinite(rtf) else "")
            + (f"ETA {_duration(eta)}" if not done and math.isfinite(eta) else "")
        ).rstrip()
        if self.tty:
            if not done and now - self._last_line < self.redraw_s:
                return
            n = int(round(pct / 100 * self.width))
            bar = "#" * n + "." * (self.width - n)
            self._write(f"\r\x1b[K{self.label} stepping [{bar}] {pct:5.1f} %  {tail}")
            self._live, self._last_line = True, now
            if done:
                self._write("\n")
                self._live = False
        elif done or pct >= self._last_pct + self.every_pct or now - self._last_line >= self.every_s:
            self._line(f"{pct:3.0f} % {tail}")
            self._last_line = now
            self._last_pct = self.every_pct * math.floor(pct / self.every_pct)
        self._finished = done

    def close(self) -> None:
        """End the live line, if one is drawn (before printing anything else)."""
        self._clear_live()
