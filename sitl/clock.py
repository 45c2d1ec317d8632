"""When the emulator steps its vehicles: the lockstep and realtime clocks as objects.

The emulator (:mod:`fomuav_link.sitl.emulator`) serves its sockets in one ``select`` loop and
asks its clock two things each time round: until when it may sleep (:meth:`Clock.wake_at`) and
whether to step ``k -> k+1`` now (:meth:`Clock.ready`). Times are wall seconds of
``time.monotonic()``; ``k`` is the control step (simulated time ``k * dt``).

- :class:`LockstepClock` (deterministic): steps once every vehicle that holds the barrier (armed,
  not in failsafe) has its setpoint for ``k``; a holder whose setpoint has not come ``timeout``
  wall seconds after the step began enters the failsafe. With no holder left it steps at the
  wall-clock rate.
- :class:`RealtimeClock`: step ``k -> k+1`` is due at ``t0 + (k+1) dt``; a step begun more than
  ``dt/10`` late counts as late, more than ``dt`` as a deadline miss (every step's lag is kept
  in ``lags``: :func:`lag_summary`); a vehicle whose newest setpoint is ``timeout`` simulated
  seconds old enters the failsafe. The loop is woken :data:`SPIN_SHARE` of a step before the
  due time and polls its sockets until then: it is already on a CPU when the step falls due,
  instead of waiting to be scheduled on a busy machine (4 interleaved pairs of idle Example 2
  runs here: 4-11 % of the steps late with the lead, 5-52 % without; bench/RESULTS.md).

What a clock needs of a vehicle is :class:`ClockVehicle` (``VehicleEndpoint`` provides it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Protocol

from fomuav_link.kinds import CLOCK_KINDS
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US

__all__ = [
    "Clock",
    "ClockVehicle",
    "LockstepClock",
    "RealtimeClock",
    "make_clock",
    "lag_summary",
    "CLOCK_KINDS",
    "SPIN_SHARE",
]

#: share of a step by which the realtime loop wakes before the due time (then polls): dt/10,
#: the lateness threshold itself; it costs the emulator up to a tenth of a core
SPIN_SHARE = 0.1


class ClockVehicle(Protocol):
    """The part of a vehicle a clock reads: is it holding the barrier, what did it receive."""

    @property
    def holds_barrier(self) -> bool: ...  # armed and not in failsafe

    pending: object | None  # lockstep: the setpoint for the current step, if it came
    latest_k: int  # realtime: the step at which the newest setpoint arrived

    def enter_failsafe(self, why: str) -> None: ...


class Clock(Protocol):
    """The contract of both clocks (see the module docstring)."""

    lockstep: bool
    late_steps: int
    deadline_misses: int

    def start(self, now: float) -> None:
        """Control begins (every vehicle armed) at wall time ``now``."""

    def wake_at(self, k: int, vehicles: Sequence[ClockVehicle]) -> float:
        """The latest wall time at which the loop must look again (``inf``: only on input)."""

    def ready(self, k: int, vehicles: Sequence[ClockVehicle], now: float) -> bool:
        """Step ``k -> k+1`` now? May put vehicles into the failsafe; counts late steps."""

    def stepped(self, now: float) -> None:
        """The step was taken at wall time ``now``."""

    def stamp_us(self, k: int) -> int:
        """The tlog timestamp of a record written at step ``k``, microseconds since the epoch."""


class LockstepClock:
    """Deterministic clock; ``timeouts[i]`` wall seconds before vehicle ``i`` is failsafed."""

    lockstep = True

    def __init__(self, dt: float, timeouts: Sequence[float]):
        self.dt = dt
        self.timeouts = [float(t) for t in timeouts]
        self.late_steps = 0
        self.deadline_misses = 0
        self._step_began = 0.0

    def start(self, now: float) -> None:
        self._step_began = now

    def wake_at(self, k: int, vehicles: Sequence[ClockVehicle]) -> float:
        waiting = [self.timeouts[i] for i, v in enumerate(vehicles) if v.holds_barrier and v.pending is None]
        if waiting:
            return self._step_began + min(waiting)
        if not any(v.holds_barrier for v in vehicles):
            return self._step_began + self.dt
        return math.inf

    def ready(self, k: int, vehicles: Sequence[ClockVehicle], now: float) -> bool:
        for i, v in enumerate(vehicles):
            if v.holds_barrier and v.pending is None and now - self._step_began >= self.timeouts[i]:
                v.enter_failsafe(f"no setpoint for {self.timeouts[i]:g} s")
        holders = [v for v in vehicles if v.holds_barrier]
        if holders:
            return all(v.pending is not None for v in holders)
        return now - self._step_began >= self.dt

    def stepped(self, now: float) -> None:
        self._step_began = now

    def stamp_us(self, k: int) -> int:
        # a fixed epoch plus simulated time: lockstep logs are reproducible
        return LOCKSTEP_EPOCH_US + int(round(k * self.dt * 1e6))


class RealtimeClock:
    """Wall-clock rate; ``timeouts[i]`` simulated seconds of setpoint silence before failsafe."""

    lockstep = False

    def __init__(self, dt: float, timeouts: Sequence[float]):
        self.dt = dt
        self.timeouts = [float(t) for t in timeouts]
        self.late_steps = 0
        self.deadline_misses = 0
        self.lags: list[float] = []  # s, how late each step began (its lag behind t0 + (k+1) dt)
        self._t0 = 0.0

    def start(self, now: float) -> None:
        self._t0 = now

    def wake_at(self, k: int, vehicles: Sequence[ClockVehicle]) -> float:
        return self._t0 + (k + 1 - SPIN_SHARE) * self.dt  # early: see the module docstring

    def ready(self, k: int, vehicles: Sequence[ClockVehicle], now: float) -> bool:
        due = self._t0 + (k + 1) * self.dt
        if now < due:
            return False
        lag = now - due
        self.lags.append(lag)
        if lag > 0.1 * self.dt:
            self.late_steps += 1
        if lag > self.dt:
            self.deadline_misses += 1
        for i, v in enumerate(vehicles):
            if v.holds_barrier and (k - v.latest_k) * self.dt >= self.timeouts[i]:
                v.enter_failsafe(f"no setpoint for {self.timeouts[i]:g} s")
        return True

    def stepped(self, now: float) -> None:
        pass

    def stamp_us(self, k: int) -> int:
        return time.time_ns() // 1000


def lag_summary(lags: Sequence[float]) -> dict:
    """Percentiles of step lags (s): ``p50``, ``p90``, ``p99``, ``max`` (empty: {})."""
    if not lags:
        return {}
    a = sorted(lags)
    n = len(a)
    return {q: a[min(n - 1, int(round(f * (n - 1))))] for q, f in (("p50", 0.5), ("p90", 0.9), ("p99", 0.99))} | {
        "max": a[-1]
    }


def make_clock(kind: str, dt: float, timeouts: Sequence[float]) -> Clock:
    """``lockstep`` or ``realtime`` (``kind`` is validated by the caller's config)."""
    return LockstepClock(dt, timeouts) if kind == "lockstep" else RealtimeClock(dt, timeouts)
