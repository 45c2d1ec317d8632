"""The state bus: how UAV processes exchange neighbour states, and an in-memory implementation.

Every UAV process (follower or leader) *publishes* its own state records and
*subscribes* to the records of the neighbours it listens to. A record is one
control step of one UAV::

    k  int64          control step (t = k * dt)
    t  float64   s    simulated time of the step
    x  float64 (3,)   m     position, NEU
    v  float64 (3,)   m/s^a a-order velocity, NEU

Records travel in :class:`StateBatch` es (consecutive steps of one UAV, in step
order), so a publisher may send up to ``tau/dt`` steps in one message without
changing what any receiver computes (SPEC 7: batching is free of consequence
because a receiver needs neighbour ``j``'s step ``k - tau/dt`` only).

Receivers collect records in a :class:`StateInbox` (thread-safe: transports
deliver from their own threads) and *wait* there until each neighbour's newest
step covers what the current step needs; the inbox wakes early when a watched
process is declared lost (liveliness), so a dead neighbour never hangs a
receiver.

Implementations:

- :class:`MemoryBus` (here): in-process, synchronous delivery, for tests and for
  threads sharing one interpreter;
- :class:`fomuav_link.transport.zenoh_bus.ZenohBus`: Eclipse Zenoh sessions,
  the fixed binary layout, liveliness tokens.

Both provide the :class:`StateBus` protocol.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fomuav_link.timebase import delay_steps

from ..errors import ConfigError, ProcessLost, StepTimeout, report_internal

__all__ = [
    "STATE_DTYPE",
    "StateBatch",
    "StatePublisher",
    "StateBus",
    "StateInbox",
    "BatchingPublisher",
    "CallbackErrors",
    "MemoryBus",
    "MemoryBusSession",
    "batch_size_for",
]

#: One record of the state stream as a numpy structured dtype (little-endian, 64 bytes).
STATE_DTYPE = np.dtype([("k", "<i8"), ("t", "<f8"), ("x", "<f8", (3,)), ("v", "<f8", (3,))])
_NO_RECORDS = np.empty(0, dtype=STATE_DTYPE)
_TRACEBACKS = 5  # callback errors written with their traceback; the rest are only counted
_NO_RECORDS.flags.writeable = False


@dataclass(frozen=True)
class StateBatch:
    """Consecutive state records of one UAV.

    ``uav`` global id; ``records`` a ``STATE_DTYPE`` array of shape (m,), steps strictly
    increasing (by one in lockstep); ``final`` marks the publisher's last batch (no more records follow).
    """

    uav: int
    records: np.ndarray
    final: bool = False

    @classmethod
    def from_arrays(cls, uav: int, k, t, x, v, final: bool = False) -> StateBatch:
        """Build a batch from (m,) steps and times and (m, 3) positions and velocities."""
        k = np.atleast_1d(np.asarray(k, dtype=np.int64))
        rec = np.empty(k.shape[0], dtype=STATE_DTYPE)
        rec["k"] = k
        rec["t"] = np.atleast_1d(np.asarray(t, dtype=np.float64))
        rec["x"] = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        rec["v"] = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        return cls(uav=uav, records=rec, final=final)

    @property
    def k(self) -> np.ndarray:
        """(m,) int64 steps."""
        return self.records["k"]

    @property
    def t(self) -> np.ndarray:
        """(m,) float64 times, s."""
        return self.records["t"]

    @property
    def x(self) -> np.ndarray:
        """(m, 3) positions, m, NEU."""
        return self.records["x"]

    @property
    def v(self) -> np.ndarray:
        """(m, 3) a-order velocities, m/s^a, NEU."""
        return self.records["v"]

    def __len__(self) -> int:
        return int(self.records.shape[0])


class StatePublisher(Protocol):
    """Sends the batches of one UAV."""

    def publish(self, batch: StateBatch) -> None: ...


class StateBus(Protocol):
    """What a UAV process needs from a transport (one session per process).

    - ``publisher(uav)``: a :class:`StatePublisher` for the UAV's state key;
    - ``subscribe(uav, inbox, measure_latency=False)``: deliver every batch of ``uav`` to
      ``inbox.deliver`` (and, where the transport can, log its latency);
    - ``declare_alive(uav)``: the process of ``uav`` is up (until the session closes or dies);
    - ``watch_alive(on_change)``: call ``on_change(uav, alive: bool)`` for every UAV token
      appearing (also those already present) or disappearing;
    - ``declare_done(uav)``: the process of ``uav`` finished its run normally (declared before
      it closes, so a watcher sees "done" before the alive token goes);
    - ``watch_done(on_done)``: call ``on_done(uav)`` for every "done" declaration;
    - ``close()``: release everything (idempotent).
    """

    def publisher(self, uav: int) -> StatePublisher: ...

    def subscribe(self, uav: int, inbox: StateInbox, measure_latency: bool = False) -> None: ...

    def declare_alive(self, uav: int) -> None: ...

    def watch_alive(self, on_change: Callable[[int, bool], None]) -> None: ...

    def declare_done(self, uav: int) -> None: ...

    def watch_done(self, on_done: Callable[[int], None]) -> None: ...

    def close(self) -> None: ...


def batch_size_for(delays_s: Iterable[float], dt: float) -> int:
    """Largest batch (records a message) that keeps every receiver of a publisher live.

    A receiver at step ``k`` needs the sender's step ``k - floor(tau/dt)`` while the sender,
    at the same step, may hold up to ``size - 1`` unpublished records; so
    ``size = max(1, min lag)`` over the sender's outgoing link delays (1 without links), with
    the lag of :func:`~fomuav_link.timebase.delay_steps`, the one the receivers use.
    """
    steps = [delay_steps(d, dt).lag for d in delays_s]
    return max(1, min(steps)) if steps else 1


class BatchingPublisher:
    """Collects one record a step and publishes them ``size`` at a time.

    ``add(k, t, x, v)`` with x, v (3,) float64; the very first record goes out alone (receivers
    evaluate a neighbour "before t = 0" at its first sample, so they need it at once), then full
    batches. ``flush(final=False)`` sends what is pending (``final``: nothing follows).
    """

    def __init__(self, uav: int, publisher: StatePublisher, size: int):
        if size < 1:
            raise ConfigError(f"size: a batch holds at least one record, got {size}")
        self.uav = uav
        self.size = int(size)
        self._pub = publisher
        self._buf = np.empty(self.size, dtype=STATE_DTYPE)
        self._n = 0
        self.messages = 0
        self.records = 0

    def add(self, k: int, t: float, x, v) -> None:
        """Append the record of step ``k``; publishes when the batch is full."""
        r = self._buf[self._n]
        r["k"] = k
        r["t"] = t
        r["x"] = x
        r["v"] = v
        self._n += 1
        if self._n == self.size or self.messages == 0:
            self.flush()

    def flush(self, final: bool = False) -> None:
        """Publish the pending records (a final batch may be empty: it still says "no more")."""
        if self._n == 0 and not final:
            return
        self._pub.publish(StateBatch(self.uav, self._buf[: self._n].copy(), final=final))
        self.messages += 1
        self.records += self._n
        self._n = 0


@dataclass
class CallbackErrors:
    """Exceptions raised inside transport callbacks (which transports would print and swallow):
    counted, the first message kept."""

    count: int = 0
    first: str = ""
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def wrap(self, fn: Callable) -> Callable:
        """``fn`` with its exceptions counted instead of propagated."""

        def guarded(*args):
            try:
                fn(*args)
            except Exception as exc:
                with self._lock:
                    self.count += 1
                    first = not self.first
                    if first:
                        self.first = f"{type(exc).__name__}: {exc}"
                if first or self.count <= _TRACEBACKS:  # the first few with their tracebacks
                    report_internal(f"a bus callback (error {self.count})", exc)

        return guarded


class StateInbox:
    """Neighbour records received so far, per source UAV, safe to feed from transport threads.

    ``deliver(batch)`` (transport side) appends records; ``wait_for(needs, timeout)`` (the
    process's main thread) blocks until every ``needs[uav]`` step has arrived; ``drain(uav)``
    returns and forgets the records received since the last drain, as a ``STATE_DTYPE`` array.
    ``lose(uav)`` marks a source as dead (from a liveliness watcher): ``wait_for`` then raises
    :class:`ProcessLost` for it, unless the inbox was built with ``hold_lost=True`` (the
    ``continue`` policy), in which case its last record stands for all later steps.
    """

    def __init__(self, sources: Iterable[int], hold_lost: bool = False):
        self.sources = tuple(int(s) for s in sources)
        self.hold_lost = hold_lost
        self._cond = threading.Condition()
        self._pending: dict[int, list[np.ndarray]] = {s: [] for s in self.sources}
        self._newest: dict[int, int] = {s: -1 for s in self.sources}
        self._final: dict[int, bool] = {s: False for s in self.sources}
        self.lost: dict[int, str] = {}
        self.gaps = 0  # batches that did not continue the previous one (lost or reordered)
        self.batches = 0

    def deliver(self, batch: StateBatch) -> None:
        """Add a batch (ignored if its source is not watched)."""
        uav = batch.uav
        if uav not in self._newest:
            return
        with self._cond:
            if len(batch):
                if int(batch.records["k"][0]) != self._newest[uav] + 1:
                    self.gaps += 1
                self._pending[uav].append(batch.records)
                self._newest[uav] = int(batch.records["k"][-1])
            self.batches += 1
            if batch.final:
                self._final[uav] = True
            self._cond.notify_all()

    def lose(self, uav: int, reason: str = "liveliness token gone") -> None:
        """Mark source ``uav`` as lost (its process died); wakes waiters."""
        if uav not in self._newest:
            return
        with self._cond:
            if not self._final[uav]:  # a publisher that said "no more" and then exited is not lost
                self.lost.setdefault(uav, reason)
            self._cond.notify_all()

    def newest(self, uav: int) -> int:
        """Newest step received from ``uav`` (-1 if none)."""
        return self._newest[uav]

    def wait_for(self, needs: dict[int, int], timeout: float | None = None) -> None:
        """Block until ``newest(uav) >= needs[uav]`` for every source in ``needs``.

        Raises :class:`ProcessLost` naming a needed source that was lost (or finished before
        reaching the step), :class:`~fomuav_link.errors.StepTimeout` after ``timeout`` s of wall time.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while True:
                missing = []
                for uav, k in needs.items():
                    if self._newest[uav] >= k:
                        continue
                    if uav in self.lost:
                        if self.hold_lost and self._newest[uav] >= 0:
                            continue
                        raise ProcessLost(
                            f"uav {uav}: lost ({self.lost[uav]}) before publishing step {k} "
                            f"(newest step received: {self._newest[uav]})"
                        )
                    if self._final[uav]:
                        raise ProcessLost(f"uav {uav}: finished at step {self._newest[uav]} before step {k}")
                    missing.append(uav)
                if not missing:
                    return
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    raise StepTimeout(
                        "waiting for neighbour steps: "
                        + ", ".join(f"uav {u} needs {needs[u]} has {self._newest[u]}" for u in missing)
                    )
                self._cond.wait(remaining if remaining is not None else 1.0)

    def drain(self, uav: int) -> np.ndarray:
        """Records of ``uav`` received since the last drain, oldest first (``STATE_DTYPE`` (m,);
        a shared read-only empty array when there is none)."""
        if not self._pending[uav]:  # most steps (batched publishers): no lock, no allocation
            return _NO_RECORDS
        with self._cond:
            parts = self._pending[uav]
            self._pending[uav] = []
        if not parts:
            return _NO_RECORDS
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


# --------------------------------------------------------------------------- in-memory bus


class MemoryBus:
    """An in-process bus: every :class:`MemoryBusSession` opened on it sees the others.

    Delivery is synchronous (``publish`` calls the subscribers' inboxes before returning),
    so a single-threaded test is deterministic. Thread-safe.
    """

    def __init__(self):
        self._lock = threading.RLock()
        self._subs: dict[int, list[StateInbox]] = {}
        self._alive: dict[int, int] = {}  # uav -> number of tokens
        self._watchers: list[Callable[[int, bool], None]] = []
        self._done: set[int] = set()
        self._done_watchers: list[Callable[[int], None]] = []
        self.callback_errors = CallbackErrors()

    def session(self) -> MemoryBusSession:
        """A new session (one per simulated process)."""
        return MemoryBusSession(self)

    # internal, called by sessions
    def _publish(self, batch: StateBatch) -> None:
        with self._lock:
            inboxes = list(self._subs.get(batch.uav, ()))
        for inbox in inboxes:
            self.callback_errors.wrap(inbox.deliver)(batch)

    def _set_alive(self, uav: int, delta: int) -> None:
        with self._lock:
            before = self._alive.get(uav, 0)
            after = before + delta
            self._alive[uav] = after
            watchers = list(self._watchers)
        if (before == 0) != (after == 0):
            for w in watchers:
                self.callback_errors.wrap(w)(uav, after > 0)


class _MemoryPublisher:
    def __init__(self, session: MemoryBusSession, uav: int):
        self._session = session
        self.uav = uav

    def publish(self, batch: StateBatch) -> None:
        if self._session.closed:
            raise ConfigError("publish: the bus session is closed")
        if batch.uav != self.uav:
            raise ConfigError(f"batch.uav: publisher of uav {self.uav} cannot send uav {batch.uav}")
        self._session.bus._publish(batch)


class MemoryBusSession:
    """One process's view of a :class:`MemoryBus` (the :class:`StateBus` protocol)."""

    def __init__(self, bus: MemoryBus):
        self.bus = bus
        self.closed = False
        self.callback_errors = bus.callback_errors  # the StateBus protocol's counter
        self._tokens: list[int] = []
        self._inboxes: list[tuple[int, StateInbox]] = []
        self._watchers: list[Callable[[int, bool], None]] = []

    def publisher(self, uav: int) -> _MemoryPublisher:
        return _MemoryPublisher(self, int(uav))

    def subscribe(self, uav: int, inbox: StateInbox, measure_latency: bool = False) -> None:
        with self.bus._lock:
            self.bus._subs.setdefault(int(uav), []).append(inbox)
        self._inboxes.append((int(uav), inbox))

    def declare_alive(self, uav: int) -> None:
        self._tokens.append(int(uav))
        self.bus._set_alive(int(uav), +1)

    def watch_alive(self, on_change: Callable[[int, bool], None]) -> None:
        with self.bus._lock:
            present = [u for u, n in self.bus._alive.items() if n > 0]
            self.bus._watchers.append(on_change)
        self._watchers.append(on_change)
        for u in sorted(present):
            self.bus.callback_errors.wrap(on_change)(u, True)

    def declare_done(self, uav: int) -> None:
        with self.bus._lock:
            self.bus._done.add(int(uav))
            watchers = list(self.bus._done_watchers)
        for w in watchers:
            self.bus.callback_errors.wrap(w)(int(uav))

    def watch_done(self, on_done: Callable[[int], None]) -> None:
        with self.bus._lock:
            present = sorted(self.bus._done)
            self.bus._done_watchers.append(on_done)
        for u in present:
            self.bus.callback_errors.wrap(on_done)(u)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        with self.bus._lock:
            for uav, inbox in self._inboxes:
                self.bus._subs[uav].remove(inbox)
            for w in self._watchers:
                self.bus._watchers.remove(w)
        for uav in self._tokens:
            self.bus._set_alive(uav, -1)

    def __enter__(self) -> MemoryBusSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
