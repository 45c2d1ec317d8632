"""The one progress reporter of ``sim``, ``compare`` and ``run``: log lines off a terminal, one
live line on a terminal, nothing when quiet (a hand-driven clock, no sleeping)."""

import io
import itertools
import re

from fomuav_link.progress import Progress


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _drive(p: Progress, clock: _Clock, steps: int, wall_per_step: float) -> None:
    p.phase("starting 3 processes")
    p.stepping(steps)
    for k in range(0, steps + 1, 5):
        clock.t += 5 * wall_per_step
        p(k, steps)


def test_off_a_terminal_it_logs_phases_and_a_line_every_ten_percent():
    out, clock = io.StringIO(), _Clock()
    p = Progress("ex/ftag", 0.01, stream=out, tty=False, clock=clock)
    _drive(p, clock, 1000, 0.001)  # 10 s simulated in 1 s wall: 10x real time
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0].endswith("ex/ftag: starting 3 processes")
    assert "stepping 1000 steps of 0.01 s (10 s simulated)" in lines[1]
    pcts = [int(m.group(1)) for m in (re.search(r": +(\d+) % t", ln) for ln in lines) if m]
    assert pcts == [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
    assert "10.0x real time" in lines[-1] and "ETA" not in lines[-1]
    assert re.search(r"ETA \d+ s", lines[3])


def test_off_a_terminal_a_slow_run_still_logs_every_ten_seconds():
    out, clock = io.StringIO(), _Clock()
    p = Progress("slow", 0.01, stream=out, tty=False, clock=clock, every_s=10.0)
    p.stepping(100_000)
    for k in range(0, 3001, 100):  # 3 % in 60 s of wall time: no 10 % boundary crossed
        clock.t += 2.0
        p(k, 100_000)
    stamps = [float(m.group(1)) for m in re.finditer(r"^\[ *([\d.]+) s\] slow: +\d+ %", out.getvalue(), re.M)]
    assert len(stamps) == 6 and all(b - a >= 10.0 for a, b in itertools.pairwise(stamps))


def test_on_a_terminal_one_live_line_is_redrawn_and_phases_get_their_own_line():
    out, clock = io.StringIO(), _Clock()
    p = Progress("ex/ftag", 0.01, stream=out, tty=True, clock=clock, redraw_s=0.1)
    _drive(p, clock, 1000, 0.001)
    p.phase("writing plots")
    text = out.getvalue()
    assert text.count("\n") == 4  # two phases before, the finished live line, one phase after
    live = text.split("\n")[2]
    frames = [f for f in live.split("\r\x1b[K") if f]
    assert len(frames) >= 5 and all(f.startswith("ex/ftag stepping [") for f in frames)
    assert "100.0 %" in frames[-1] and "real time" in frames[-1]
    assert text.rstrip().endswith("ex/ftag: writing plots")


def test_quiet_writes_nothing():
    out, clock = io.StringIO(), _Clock()
    p = Progress("q", 0.01, stream=out, quiet=True, tty=True, clock=clock)
    _drive(p, clock, 100, 0.01)
    p.close()
    assert out.getvalue() == ""


def test_start_up_says_who_is_awaited_every_ten_seconds_off_a_terminal_and_live_on_one():
    for tty in (False, True):
        out, clock = io.StringIO(), _Clock()
        p = Progress("run", 0.01, stream=out, tty=tty, clock=clock)
        p.phase("starting 4 processes")
        for i in range(250):  # 25 s of polls every 0.1 s
            clock.t += 0.1
            p.waiting("2/3 up", ["controller 1"] if i < 240 else [])
        p.phase("all 4 processes alive after 25.0 s")
        text = out.getvalue()
        if not tty:
            lines = [ln for ln in text.splitlines() if "still starting" in ln]
            stamps = [float(ln.split("]")[0].strip("[ s")) for ln in lines]
            assert len(stamps) == 2 and 10.0 <= stamps[0] <= 10.5 and stamps[1] - stamps[0] >= 10.0, lines
            assert lines[0].endswith("still starting: 2/3 up after 10 s, waiting for controller 1")
        else:
            assert text.count("\n") == 2 and "run starting: 2/3 up after 24 s" in text
            assert text.rstrip().endswith("run: all 4 processes alive after 25.0 s")
