"""Payload mass schedules: steps and linear ramps, vectorised over vehicles.

A schedule is a time-ordered list of :class:`~fomuav_link.scenario.PayloadBreakpoint`
``{t, mass, ramp}``: from ``t`` the payload moves linearly to ``mass`` over ``ramp`` seconds
(``ramp = 0`` is a step). Before the first breakpoint the payload is 0 kg (so a first breakpoint at
``t = 0`` sets the initial payload). The scenario guarantees the breakpoints do not overlap
(``t_b >= t_{b-1} + ramp_{b-1}``).

Evaluation, exactly (the FMU's C code repeats it): ``p = 0``; for each breakpoint ``b`` in order,
with ``end_b = t_b + ramp_b`` computed once,

    if t >= end_b:                    p = mass_b                     (a step takes the new mass at t = t_b)
    elif ramp_b > 0 and t >= t_b:     p = p + (mass_b - p) * ((t - t_b) / ramp_b)

The total mass of the vehicle is ``m(t) = m_u + p(t)`` (see :meth:`PayloadSchedule.total_mass`).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from ..scenario import PayloadBreakpoint

__all__ = ["PayloadSchedule"]


class PayloadSchedule:
    """Payload of ``n`` vehicles over time, kg.

    Args:
        schedules: one breakpoint sequence per vehicle (time-ordered, non-overlapping).
        m_u: airframe masses, kg, ``(n,)`` or a scalar (for :meth:`total_mass`).
    """

    def __init__(self, schedules: Sequence[Sequence[PayloadBreakpoint]], m_u: float | Sequence[float] = 0.0):
        schedules = tuple(tuple(s) for s in schedules)
        self.schedules = schedules
        """The breakpoints of each vehicle, as given (tuples)."""
        if not schedules:
            raise ConfigError("schedules: need at least one vehicle's payload schedule")
        n = len(schedules)
        nb = max(len(s) for s in schedules)
        self._t = np.zeros((nb, n))
        self._end = np.zeros((nb, n))
        self._ramp = np.ones((nb, n))  # 1 where unused: never divides by 0
        self._mass = np.zeros((nb, n))
        self._step = np.zeros((nb, n), dtype=bool)
        self._active = np.zeros((nb, n), dtype=bool)
        for i, sched in enumerate(schedules):
            last = -np.inf
            for b, bp in enumerate(sched):
                if not (bp.t >= last and bp.ramp >= 0 and bp.mass >= 0):
                    raise ConfigError(
                        f"schedules[{i}][{b}]: breakpoints need t >= previous t + ramp, ramp >= 0, mass >= 0; got {bp}"
                    )
                self._t[b, i] = bp.t
                self._end[b, i] = bp.t + bp.ramp
                self._mass[b, i] = bp.mass
                self._step[b, i] = bp.ramp == 0
                if bp.ramp > 0:
                    self._ramp[b, i] = bp.ramp
                self._active[b, i] = True
                last = bp.t + bp.ramp
        self._has_ramp = [bool(np.any(self._active[b] & ~self._step[b])) for b in range(nb)]
        # without ramps the payload is a function of which breakpoint times t_b <= t: of the
        # number of distinct step times <= t (total_mass_grid caches one block per such count)
        self._step_times = None if any(self._has_ramp) else sorted(set(self._end[self._active].tolist()))
        self._rows: dict[tuple[int, int], np.ndarray] = {}
        self._m_u = np.broadcast_to(np.asarray(m_u, dtype=np.float64), (n,)).copy()
        if np.any(self._m_u < 0):
            raise ConfigError(f"m_u: airframe masses must be >= 0 kg, got {self._m_u}")
        self._n = n

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self._n

    def mass(self, t: float | np.ndarray) -> np.ndarray:
        """Payload at time ``t`` (s): ``(n,)`` kg for a scalar ``t``; ``(len(t), n)`` for a 1-D array."""
        tt = np.asarray(t, dtype=np.float64)
        tcol = tt[..., None]  # broadcast against the vehicle axis
        p = np.zeros(tt.shape + (self._n,))
        for b in range(self._t.shape[0]):
            done = self._active[b] & (tcol >= self._end[b])
            if self._has_ramp[b]:
                ramping = self._active[b] & ~self._step[b] & (tcol >= self._t[b]) & ~done
                ramp_value = p + (self._mass[b] - p) * ((tcol - self._t[b]) / self._ramp[b])
                p = np.where(ramping, ramp_value, p)
            p = np.where(done, self._mass[b], p)
        return p

    def total_mass(self, t: float | np.ndarray) -> np.ndarray:
        """``m(t) = m_u + payload(t)``, kg, shaped like :meth:`mass`."""
        return self._m_u + self.mass(t)

    def total_mass_grid(self, ts: Sequence[float]) -> np.ndarray:
        """:meth:`total_mass` at the ascending times ``ts`` (s): ``(len(ts), n)`` kg, bit-identical
        to ``total_mass(np.array(ts))`` (possibly a read-only view). Without ramps and with no
        breakpoint in ``(ts[0], ts[-1]]`` every row is the (cached) row of ``ts[0]``."""
        times = self._step_times
        if times is None or not ts:
            return self.total_mass(np.array(ts, dtype=np.float64))
        first = bisect.bisect_right(times, ts[0])
        if bisect.bisect_right(times, ts[-1]) != first:
            return self.total_mass(np.array(ts, dtype=np.float64))
        key = (first, len(ts))
        block = self._rows.get(key)
        if block is None:
            block = self._rows[key] = np.broadcast_to(self.total_mass(float(ts[0])), (len(ts), self._n))
        return block

    @property
    def m_u(self) -> np.ndarray:
        """Airframe masses, kg, ``(n,)`` (a copy)."""
        return self._m_u.copy()
