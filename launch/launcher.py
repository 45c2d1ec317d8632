"""Starting and supervising the processes of a distributed run.

The :class:`Supervisor` spawns every process of a run (``sys.executable -m
fomuav_link <subcommand> ...``, each in its own process group so that a
terminal's Ctrl-C reaches only the launcher, which forwards it), writes each
one's stdout and stderr to its own log file, and watches them two ways:

- **liveliness** (zenoh): every UAV process declares ``fomuav/<run>/uav/<i>/alive``
  when it is ready and ``.../done`` when it finished normally; a token that goes
  without "done" is a lost process (SPEC 7: the DELETE arrives 2-3 ms after a
  SIGKILL, a frozen process after the lease);
- **the child itself**: an unexpected exit (non-zero status, or a vehicle process
  that stops before the run is over) seen by polling every ``poll_s``.

A loss is handled per ``scenario.run.on_process_loss``: ``abort`` waits
``grace_s`` (so the lost controller's vehicle reaches its failsafe and logs it),
then stops everything; ``continue`` lets the run go on (neighbours hold the lost
UAV's last state). Stopping sends SIGINT, then SIGTERM, then SIGKILL after
``stop_timeout_s`` each, so every process gets the chance to close its logs.

The outcome is a :class:`SupervisionResult`: a :class:`~fomuav_link.results.RunStatus`,
a message naming the failed process (name, pid, exit status or signal, how it
was detected and how fast), and one :class:`ProcessOutcome` per process.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from fomuav_link.errors import ConfigError
from fomuav_link.kinds import PROCESS_LOSS_POLICIES

__all__ = [
    "ProcessSpec",
    "ProcessOutcome",
    "SupervisionResult",
    "Supervisor",
    "fomuav_argv",
    "describe_returncode",
    "log_tail",
    "log_cause",
]

TAIL_LINES = 10  # lines of a lost process's log shown on the terminal and kept in processes.json
_CAUSE_WORDS = ("error", "errno", "failed", "exception", "traceback", "refused", "cannot", "lost")


def _batch_schedule(pid: int) -> bool:
    """SCHED_BATCH for process ``pid`` (False where refused or unsupported)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_BATCH, os.sched_param(0))
        return True
    except (AttributeError, OSError):
        return False


def fomuav_argv(subcommand: str, *args: str) -> list[str]:
    """``[sys.executable, "-m", "fomuav_link", "--parent-pid", <this pid>, subcommand, *args]``:
    the child ends when this process dies, SIGKILL included (:mod:`.orphans`)."""
    return [sys.executable, "-m", "fomuav_link", "--parent-pid", str(os.getpid()), subcommand, *map(str, args)]


def describe_returncode(rc: int | None) -> str:
    """``"exit status 3"``, ``"killed by SIGKILL"`` or ``"still running"``."""
    if rc is None:
        return "still running"
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit status {rc}"


def log_tail(path: str | Path, lines: int = TAIL_LINES, max_bytes: int = 65536) -> list[str]:
    """The last ``lines`` non-empty lines of the log at ``path`` (read from its last ``max_bytes``;
    an absent or unreadable log gives ``["(log <path>: <why>)"]``)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - max_bytes))
            text = fh.read().decode("utf-8", errors="replace")
    except OSError as exc:
        return [f"(log {path}: {exc.strerror or exc})"]
    return [ln.rstrip() for ln in text.splitlines() if ln.strip()][-lines:]


def log_cause(tail: Sequence[str]) -> str:
    """The line of ``tail`` that most likely says why a process failed: the last one naming an
    error (``Errno``, ``Error``, ``failed``, ...), else the last line, else ``""``."""
    for line in reversed(tail):
        low = line.lower()
        if any(w in low for w in _CAUSE_WORDS):
            return line.strip()
    return tail[-1].strip() if tail else ""


@dataclass(frozen=True)
class ProcessSpec:
    """One process of a run.

    ``name`` for messages (``"controller 3"``); ``argv`` the command; ``log`` the file that gets
    its stdout and stderr; ``uavs`` the UAV ids whose liveliness tokens it declares (empty for
    processes without zenoh, such as the vehicle emulator); ``prefix`` prepended to ``argv``
    (e.g. ``("ip", "netns", "exec", "ns1")``); ``finishes``: it exits by itself, with status 0,
    at the end of a run (controllers, leaders), otherwise the launcher stops it once the others
    are done (vehicles); ``batch``: may run under SCHED_BATCH (the supervisor's ``sched_batch``);
    False for the process that keeps a realtime clock, which must preempt the others when its
    step falls due.
    """

    name: str
    argv: tuple[str, ...]
    log: Path
    uavs: tuple[int, ...] = ()
    prefix: tuple[str, ...] = ()
    finishes: bool = True
    batch: bool = True


@dataclass
class ProcessOutcome:
    """What became of one process: ``returncode`` (negative: killed by that signal), ``lost``
    with ``reason`` and ``detected_by`` (``liveliness``, ``exit`` or ``start_timeout``), wall times
    (``time.time()``); ``log_tail``: a lost process's last log lines (Supervisor.keep_log_tails)."""

    name: str
    pid: int
    log: str
    returncode: int | None = None
    lost: bool = False
    reason: str = ""
    detected_by: str = ""
    detected_at: float | None = None
    exited_at: float | None = None
    log_tail: list[str] = field(default_factory=list)  # a lost process's last log lines

    @property
    def status(self) -> str:
        return describe_returncode(self.returncode)


@dataclass
class SupervisionResult:
    """The end of a supervised run: ``status`` a RunStatus value (``completed``, ``process_lost``,
    ``interrupted``, ``timeout``), ``message``, the processes' outcomes, wall ``elapsed_s`` from
    the start signal, and the names of lost processes."""

    status: str
    message: str
    outcomes: list[ProcessOutcome]
    elapsed_s: float
    lost: list[str] = field(default_factory=list)
    start_s: float = 0.0  # wall time from spawn to "all alive"

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "message": self.message,
            "elapsed_s": self.elapsed_s,
            "start_s": self.start_s,
            "lost": self.lost,
            "processes": [
                {
                    "name": o.name,
                    "pid": o.pid,
                    "log": o.log,
                    "returncode": o.returncode,
                    "status": o.status,
                    "lost": o.lost,
                    "reason": o.reason,
                    "detected_by": o.detected_by,
                    "detected_at": o.detected_at,
                    "exited_at": o.exited_at,
                    "log_tail": o.log_tail,
                }
                for o in self.outcomes
            ],
        }


class Supervisor:
    """Spawns and watches the processes of one run (see the module docstring).

    Args:
        specs: the processes, started in this order.
        bus: an open state bus (the launcher's zenoh monitor or router session) used to watch
            liveliness and, if ``progress_uavs`` are given, their steps for the progress report.
        policy: ``abort`` or ``continue`` on a lost process.
        grace_s: after a loss under ``abort``, how long to let the run continue before stopping
            (the lost controller's vehicle needs its setpoint timeout to enter failsafe).
        stall_s: abort with ``timeout`` when no progress is seen for this long (wall s).
        on_progress: called with the newest step any of ``progress_uavs`` reached, about every 0.2 s
            (several, so that one lost process does not stop the progress under ``continue``).
        suspect_s: a token gone without "done" from a process that still runs after this long (s)
            is a loss (a dead child is one at once; a child exiting 0 is not).
        sched_batch: put every child under SCHED_BATCH (SPEC 7: fewer wake-up preemptions when
            two dozen processes share two cores).
    """

    def __init__(
        self,
        specs: Sequence[ProcessSpec],
        bus,
        *,
        policy: str = "abort",
        grace_s: float = 1.0,
        stall_s: float = 60.0,
        stop_timeout_s: float = 10.0,
        poll_s: float = 0.02,
        env: dict | None = None,
        progress_uavs: Sequence[int] = (),
        on_progress: Callable[[int], None] | None = None,
        suspect_s: float = 2.0,
        sched_batch: bool = True,
    ):
        if policy not in PROCESS_LOSS_POLICIES:
            raise ConfigError(f"run.on_process_loss: must be one of {PROCESS_LOSS_POLICIES}, got {policy!r}")
        self.specs = list(specs)
        self.bus = bus
        self.policy = policy
        self.grace_s = grace_s
        self.stall_s = stall_s
        self.stop_timeout_s = stop_timeout_s
        self.poll_s = poll_s
        self.env = env
        self.progress_uavs = tuple(progress_uavs)
        self.on_progress = on_progress
        self._events: queue.SimpleQueue = queue.SimpleQueue()
        self._procs: list[subprocess.Popen] = []
        self._logs: list = []
        self._outcomes: list[ProcessOutcome] = []
        self._alive: set[int] = set()
        self._done: set[int] = set()
        self._owner: dict[int, int] = {}  # uav -> index of its process
        self._progress = -1
        self._progress_at = time.monotonic()
        self._interrupted: str | None = None
        self._old_handlers: dict = {}
        self._inbox = None
        self._suspects: dict[int, tuple[int, float]] = {}  # process index -> (uav, time token went)
        self.suspect_s = suspect_s
        self.sched_batch = sched_batch

    # ------------------------------------------------------------------ events

    def _on_alive(self, uav: int, alive: bool) -> None:
        self._events.put(("alive" if alive else "gone", uav, time.time()))

    def _on_done(self, uav: int) -> None:
        self._events.put(("done", uav, time.time()))

    def _on_signal(self, signum, _frame) -> None:
        self._events.put(("signal", signum, time.time()))

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Watch liveliness, install SIGINT/SIGTERM forwarding, spawn every process."""
        from fomuav_link.transport.bus import StateInbox

        self.bus.watch_alive(self._on_alive)
        self.bus.watch_done(self._on_done)
        if self.progress_uavs:
            self._inbox = StateInbox(self.progress_uavs)
            for u in self.progress_uavs:
                self.bus.subscribe(u, self._inbox)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old_handlers[sig] = signal.signal(sig, self._on_signal)
        for idx, spec in enumerate(self.specs):
            spec.log.parent.mkdir(parents=True, exist_ok=True)
            fh = open(spec.log, "w")
            self._logs.append(fh)
            proc = subprocess.Popen(
                [*spec.prefix, *spec.argv],
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                process_group=0,
                env=self.env,
            )
            self._procs.append(proc)
            if self.sched_batch and spec.batch:
                _batch_schedule(proc.pid)
            self._outcomes.append(ProcessOutcome(spec.name, proc.pid, str(spec.log)))
            for u in spec.uavs:
                self._owner[u] = idx

    def _lose(self, idx: int, reason: str, by: str, at: float) -> bool:
        o = self._outcomes[idx]
        if o.lost:
            return False
        o.lost, o.reason, o.detected_by, o.detected_at = True, reason, by, at
        return True

    def _handle(self, ev) -> int | None:
        """Apply one event; returns the index of a newly lost process, if any."""
        kind, arg, at = ev
        if kind == "alive":
            self._alive.add(arg)
        elif kind == "done":
            self._done.add(arg)
        elif kind == "gone":
            self._alive.discard(arg)
            idx = self._owner.get(arg)
            if idx is not None and arg not in self._done:
                # "done" may still be on its way (it is declared just before the session closes):
                # a child that exits 0 soon is not lost; one that is dead or still running is.
                self._suspects.setdefault(idx, (arg, at))
        elif kind == "signal":
            self._interrupted = signal.Signals(arg).name
        return None

    def _check_suspects(self) -> list[int]:
        lost = []
        now = time.time()
        for idx, (uav, at) in list(self._suspects.items()):
            rc = self._procs[idx].poll()
            if uav in self._done or rc == 0:
                del self._suspects[idx]
                continue
            if rc is not None or now - at > self.suspect_s:
                del self._suspects[idx]
                if self._lose(idx, f"liveliness token of uav {uav} gone without 'done'", "liveliness", at):
                    lost.append(idx)
        return lost

    def _drain(self, timeout: float) -> list[int]:
        lost = []
        try:
            ev = self._events.get(timeout=timeout)
        except queue.Empty:
            return lost
        while True:
            idx = self._handle(ev)
            if idx is not None:
                lost.append(idx)
            try:
                ev = self._events.get_nowait()
            except queue.Empty:
                return lost

    def _poll_children(self, run_over: bool) -> list[int]:
        lost = []
        now = time.time()
        for idx, (spec, proc) in enumerate(zip(self.specs, self._procs)):
            rc = proc.poll()
            o = self._outcomes[idx]
            if rc is None or o.exited_at is not None:
                continue
            o.returncode, o.exited_at = rc, now
            bad = rc != 0 or (not spec.finishes and not run_over)
            if bad and self._lose(idx, describe_returncode(rc), "exit", now):
                lost.append(idx)
        return lost

    def wait_alive(self, timeout: float, on_wait: Callable[[int, int, list[str]], None] | None = None) -> float:
        """Block until every UAV token is present (s taken); raises ProcessLost naming the missing
        or dead processes. ``on_wait(up, total, waiting_for)`` is called at every poll: how many
        of the processes with liveliness tokens have declared all of theirs, of how many, and the
        names of the others."""
        from fomuav_link.errors import ProcessLost

        t0 = time.monotonic()
        want = set(self._owner)
        while True:
            if on_wait is not None:
                seen = self._alive | self._done
                token_specs = [s for s in self.specs if s.uavs]
                names = [s.name for s in token_specs if not set(s.uavs) <= seen]
                on_wait(len(token_specs) - len(names), len(token_specs), names)
            lost = self._drain(self.poll_s) + self._check_suspects() + self._poll_children(run_over=False)
            if self._interrupted:
                raise KeyboardInterrupt(self._interrupted)
            if lost:
                raise ProcessLost(self._loss_message(lost[0], phase="while starting"))
            if want <= (self._alive | self._done):
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout:
                missing = sorted(want - self._alive)
                late = sorted({self._owner[u] for u in missing})
                for idx in late:  # lost too: their last log lines are kept and shown
                    self._lose(
                        idx, f"not alive after {timeout:.0f} s (run.start_timeout)", "start_timeout", time.time()
                    )
                names = [self.specs[i].name for i in late]
                raise ProcessLost(
                    f"not alive after {timeout:.0f} s (run.start_timeout): {', '.join(names)}; see their logs"
                )

    def _loss_message(self, idx: int, phase: str = "") -> str:
        o, spec = self._outcomes[idx], self.specs[idx]
        proc = self._procs[idx]
        rc = proc.poll()
        o.returncode = rc if rc is not None else o.returncode
        how = describe_returncode(o.returncode)
        detail = f"{spec.name} (pid {o.pid}) lost{' ' + phase if phase else ''}: {o.reason}"
        if o.detected_by == "liveliness":
            detail += f"; process {how}"
        cause = log_cause(log_tail(spec.log)) if rc is not None else ""
        return (
            f"{detail}; detected by {o.detected_by}"
            + (f"; its log says: {cause}" if cause else "")
            + (f"; log {spec.log}")
        )

    def supervise(self, total_steps: int) -> SupervisionResult:
        """Run until every finishing process exited 0, a loss (abort policy), a signal or a stall."""
        t0 = time.monotonic()
        self._progress_at = t0
        lost_idx: list[int] = []
        abort_at: float | None = None
        status, message = "completed", ""
        last_report = 0.0
        while True:
            new = self._drain(self.poll_s)
            new += self._check_suspects()
            # every finishing process has exited: with status 0, or lost (already counted)
            finishing_done = all(
                p.poll() is not None and (p.poll() == 0 or o.lost)
                for s, p, o in zip(self.specs, self._procs, self._outcomes)
                if s.finishes
            )
            new += self._poll_children(run_over=finishing_done)
            for idx in new:
                lost_idx.append(idx)
                if self.policy == "abort" and abort_at is None:
                    abort_at = time.monotonic() + self.grace_s
            now = time.monotonic()
            if self._inbox is not None:
                k = max(self._inbox.newest(u) for u in self.progress_uavs)
                if k != self._progress:
                    self._progress, self._progress_at = k, now
                if self.on_progress is not None and now - last_report > 0.2:
                    self.on_progress(max(k, 0))
                    last_report = now
            if self._interrupted:
                status, message = "interrupted", f"interrupted by {self._interrupted}; every process stopped"
                break
            if abort_at is not None and now >= abort_at:
                status = "process_lost"
                message = self._loss_message(lost_idx[0])
                if len(lost_idx) > 1:
                    message += f" (and {len(lost_idx) - 1} more: {', '.join(self.specs[i].name for i in lost_idx[1:])})"
                break
            if finishing_done and abort_at is None:
                if lost_idx:
                    status = "process_lost"
                    message = "continued after losing " + "; ".join(self._loss_message(i) for i in lost_idx)
                break
            if self._inbox is not None and now - self._progress_at > self.stall_s:
                waiting = [s.name for s, p in zip(self.specs, self._procs) if s.finishes and p.poll() is None]
                status = "timeout"
                message = (
                    f"no progress for {self.stall_s:.0f} s at step {self._progress} of {total_steps}; "
                    f"still running: {', '.join(waiting)}"
                )
                break
        elapsed = time.monotonic() - t0
        return SupervisionResult(status, message, self._outcomes, elapsed, [self.specs[i].name for i in lost_idx])

    def stop(self) -> None:
        """SIGINT every running process, then SIGTERM, then SIGKILL (``stop_timeout_s`` each);
        records exit statuses."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p in self._procs if p.poll() is None]
            if not running:
                break
            for p in running:
                try:
                    p.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + self.stop_timeout_s
            for p in running:
                try:
                    p.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        now = time.time()
        for o, p in zip(self._outcomes, self._procs):
            if o.exited_at is None and p.poll() is not None:
                o.returncode, o.exited_at = p.returncode, now

    def keep_log_tails(self) -> None:
        """Store the last lines of every lost process's log in its outcome (call after stop())."""
        for o in self._outcomes:
            if o.lost:
                o.log_tail = log_tail(o.log)

    def close(self) -> None:
        """Stop what still runs, close every log, restore the signal handlers."""
        try:
            self.stop()
        finally:
            for fh in self._logs:
                fh.close()
            self._logs.clear()
            for sig, old in self._old_handlers.items():
                signal.signal(sig, old)
            self._old_handlers.clear()

    @property
    def pids(self) -> dict[str, int]:
        """name -> pid of every spawned process."""
        return {s.name: p.pid for s, p in zip(self.specs, self._procs)}

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
