"""Delayed neighbour states: stamped histories evaluated at ``t - tau`` in simulated time.

A sample is stamped with its control step ``k`` and lives at ``t = k * dt`` (computed as that
product). A query at time ``t`` takes the samples at ``t_a = k_a dt <= t < t_b = (k_a + 1) dt``
and applies :func:`interpolate`, the one formula every part of the project uses::

    x_a + (x_b - x_a) * ((t - t_a) / (t_b - t_a))       x_a exactly if t == t_a, x_b exactly if t == t_b

``k_a`` is found as ``floor(t / dt)`` and then corrected by one step either way so that
``k_a * dt <= t < (k_a + 1) * dt`` holds for the products themselves. Queries before the first
sample return the first sample (a neighbour's state "before t = 0" is its initial state); queries
past the newest sample are an error (the caller waits until :meth:`DelayedHistory.ready`).

:func:`query_time` turns "step ``k`` minus a delay" into a query time, exactly ``(k - m) * dt``
when the delay is a whole number ``m`` of steps (so the sample is returned unchanged).

:class:`DelayedHistory` keeps one neighbour (the processes); :class:`HistoryRing` keeps all
agents at once (the simulator) and returns bit-identical values for the same samples.
"""

from __future__ import annotations

import math

import numpy as np

from fomuav_link.timebase import delay_steps

from ..errors import ConfigError, NumericalError, UsageError

__all__ = ["interpolate", "query_time", "DelayedHistory", "HistoryRing"]


def interpolate(t_query, t_a, x_a, t_b, x_b) -> np.ndarray:
    """Linear interpolation between samples ``x_a`` at ``t_a`` and ``x_b`` at ``t_b`` (arrays
    ``(..., d)``; times scalars or arrays shaped ``(...)``), evaluated at ``t_query``:
    ``x_a + (x_b - x_a) * ((t_query - t_a) / (t_b - t_a))``, returning ``x_a`` exactly when
    ``t_query == t_a`` and ``x_b`` exactly when ``t_query == t_b``. Elementwise, so a batch equals
    its rows computed one by one."""
    tq = np.asarray(t_query, dtype=np.float64)
    ta = np.asarray(t_a, dtype=np.float64)
    tb = np.asarray(t_b, dtype=np.float64)
    xa = np.asarray(x_a, dtype=np.float64)
    xb = np.asarray(x_b, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        frac = ((tq - ta) / (tb - ta))[..., None]
        mixed = xa + (xb - xa) * frac
    return np.where((tq == ta)[..., None], xa, np.where((tq == tb)[..., None], xb, mixed))


def query_time(k: int, dt: float, delay_s: float) -> float:
    """The time ``k * dt - delay_s`` at which a receiver at step ``k`` evaluates a neighbour, s.
    When the delay is a whole number ``m`` of steps (:func:`~fomuav_link.timebase.delay_steps`),
    it is ``(k - m) * dt`` exactly (the neighbour's sample ``k - m``, no interpolation)."""
    d = delay_steps(delay_s, dt)
    if d.exact:
        return (k - d.lag) * dt
    return k * dt - delay_s


def _locate(t: float, dt: float) -> int:
    """The step ``k_a`` with ``k_a * dt <= t < (k_a + 1) * dt`` (the products as computed)."""
    ka = math.floor(t / dt)
    if ka * dt > t:
        ka -= 1
    elif (ka + 1) * dt <= t:
        ka += 1
    return ka


def _locate_many(t: np.ndarray, dt: float) -> np.ndarray:
    """Vectorised :func:`_locate` (same products, same corrections)."""
    ka = np.floor(t / dt).astype(np.int64)
    ka = np.where(ka * dt > t, ka - 1, ka)
    return np.where((ka + 1) * dt <= t, ka + 1, ka)


def _capacity(dt: float, capacity_s: float) -> int:
    if not (dt > 0 and math.isfinite(dt)):
        raise ConfigError(f"dt: must be a finite number > 0 s, got {dt}")
    if not (capacity_s >= 0 and math.isfinite(capacity_s)):
        raise ConfigError(f"capacity_s: must be a finite number >= 0 s, got {capacity_s}")
    return int(math.ceil(capacity_s / dt)) + 2


class DelayedHistory:
    """The recent stamped states of one neighbour.

    Args:
        dt: control step, s (a sample of step ``k`` is at ``k * dt``).
        capacity_s: how far back queries may reach behind the newest sample, s (the link delay
            plus any margin); older samples are dropped.

    Counters: ``duplicates`` (a step already held, dropped), ``out_of_order`` (older than the
    newest, dropped), ``missing`` (steps skipped between consecutive samples).
    """

    def __init__(self, dt: float, capacity_s: float):
        self.dt = float(dt)
        self._cap = _capacity(self.dt, capacity_s)
        self._steps = np.full(self._cap, -1, dtype=np.int64)
        self._x = np.zeros((self._cap, 3))
        self._v = np.zeros((self._cap, 3))
        self._first: tuple[int, np.ndarray, np.ndarray] | None = None
        self._newest: int | None = None
        self.duplicates = 0
        self.out_of_order = 0
        self.missing = 0

    @property
    def newest_step(self) -> int | None:
        """Stamp of the newest sample (None before the first)."""
        return self._newest

    def add(self, k: int, x, v) -> bool:
        """Store the sample of step ``k``: position ``x`` (3,) m, velocity ``v`` (3,) m/s^a.
        Returns False (and counts it) for a duplicate or out-of-order stamp."""
        x = np.array(x, dtype=np.float64)
        v = np.array(v, dtype=np.float64)
        if x.shape != (3,) or v.shape != (3,):
            raise ConfigError(f"x, v: must have shape (3,), got {x.shape}, {v.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            raise NumericalError(f"x, v: non-finite neighbour state at step {k}: x={x.tolist()}, v={v.tolist()}")
        k = int(k)
        if self._newest is not None:
            if k == self._newest:
                self.duplicates += 1
                return False
            if k < self._newest:
                self.out_of_order += 1
                return False
            self.missing += k - self._newest - 1
        else:
            self._first = (k, x.copy(), v.copy())
        slot = k % self._cap
        self._steps[slot] = k
        self._x[slot] = x
        self._v[slot] = v
        self._newest = k
        return True

    def ready(self, t: float) -> bool:
        """Whether :meth:`at` can answer for time ``t`` now (a sample at or after ``t`` exists)."""
        return self._newest is not None and t <= self._newest * self.dt

    def _sample(self, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        slot = k % self._cap
        if self._steps[slot] != k:
            return None
        return self._x[slot], self._v[slot]

    def _bracket(self, ka: int) -> tuple[int, int]:
        """Held stamps ``(a, b)`` with ``a <= ka < b`` (``b`` the next held one), across gaps."""
        held = np.sort(self._steps[self._steps >= 0])
        i = int(np.searchsorted(held, ka, side="right"))
        if i == 0:
            raise UsageError(
                f"t: step {ka} is older than the history holds (oldest {int(held[0])}, capacity {self._cap} steps)"
            )
        return int(held[i - 1]), int(held[i]) if i < len(held) else int(held[i - 1])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The neighbour's ``(x (3,), v (3,))`` at simulated time ``t`` s (see the module doc)."""
        if self._newest is None or self._first is None:
            raise UsageError("t: the history holds no sample yet")
        t = float(t)
        k0, x0, v0 = self._first
        if t <= k0 * self.dt:
            return x0.copy(), v0.copy()
        if t > self._newest * self.dt:
            raise UsageError(
                f"t: {t} s is beyond the newest sample (step {self._newest}, {self._newest * self.dt} s); wait until ready(t)"
            )
        ka = _locate(t, self.dt)
        a, b = self._sample(ka), self._sample(ka + 1)
        ka_, kb_ = ka, ka + 1
        if a is None or (b is None and t != ka * self.dt):
            ka_, kb_ = self._bracket(ka)
            a, b = self._sample(ka_), self._sample(kb_)
        if b is None:  # t == ka * dt exactly: the sample itself
            b, kb_ = a, ka_ + 1
        ta, tb = ka_ * self.dt, kb_ * self.dt
        return interpolate(t, ta, a[0], tb, b[0]), interpolate(t, ta, a[1], tb, b[1])


class HistoryRing:
    """Stamped states of ``n_agents`` agents at once, all sampled every step (the simulator).

    ``at(agents, t)`` returns, for each query row, exactly what a :class:`DelayedHistory` fed the
    same samples of that agent returns (same location of ``k_a``, same :func:`interpolate`).

    Args:
        dt: control step, s.
        capacity_s: how far back queries may reach behind the newest step, s.
        n_agents: number of agents (rows of ``x``/``v`` in :meth:`add`).
    """

    def __init__(self, dt: float, capacity_s: float, n_agents: int):
        self.dt = float(dt)
        self._cap = _capacity(self.dt, capacity_s)
        if n_agents < 1:
            raise ConfigError(f"n_agents: must be >= 1, got {n_agents}")
        self.n_agents = int(n_agents)
        self._x = np.zeros((self._cap, self.n_agents, 3))
        self._v = np.zeros((self._cap, self.n_agents, 3))
        self._first_k: int | None = None
        self._first_x = np.zeros((self.n_agents, 3))
        self._first_v = np.zeros((self.n_agents, 3))
        self._newest: int | None = None

    @property
    def newest_step(self) -> int | None:
        """Stamp of the newest step (None before the first)."""
        return self._newest

    def add(self, k: int, x, v) -> None:
        """Store every agent's state at step ``k`` (``x``, ``v`` (n_agents, 3)); steps must be consecutive."""
        x = np.asarray(x, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        shape = (self.n_agents, 3)
        if x.shape != shape or v.shape != shape:
            raise ConfigError(f"x, v: must have shape {shape}, got {x.shape}, {v.shape}")
        if self._newest is not None and k != self._newest + 1:
            raise UsageError(f"k: steps must be consecutive, got {k} after {self._newest}")
        if self._first_k is None:
            self._first_k = int(k)
            self._first_x, self._first_v = x.copy(), v.copy()
        slot = k % self._cap
        self._x[slot] = x
        self._v[slot] = v
        self._newest = int(k)

    def at(self, agents, t) -> tuple[np.ndarray, np.ndarray]:
        """States of ``agents`` (M,) int rows at times ``t`` (M,) s: ``(x (M, 3), v (M, 3))``."""
        if self._newest is None or self._first_k is None:
            raise UsageError("t: the history holds no sample yet")
        agents = np.asarray(agents, dtype=np.intp)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), agents.shape)
        t_first, t_new = self._first_k * self.dt, self._newest * self.dt
        if np.any(t > t_new):
            raise UsageError(f"t: {float(t.max())} s is beyond the newest step {self._newest} ({t_new} s)")
        before = t <= t_first
        ka = _locate_many(np.where(before, t_first, t), self.dt)
        if np.any(ka[~before] < self._newest - self._cap + 1):
            raise UsageError(f"t: a query reaches older than the ring holds ({self._cap} steps)")
        kb = np.minimum(ka + 1, self._newest)
        sa, sb = ka % self._cap, kb % self._cap
        ta, tb = ka * self.dt, (ka + 1) * self.dt
        x = interpolate(t, ta, self._x[sa, agents], tb, self._x[sb, agents])
        v = interpolate(t, ta, self._v[sa, agents], tb, self._v[sb, agents])
        x = np.where(before[:, None], self._first_x[agents], x)
        v = np.where(before[:, None], self._first_v[agents], v)
        return x, v

    def at_steps(self, agents, steps) -> tuple[np.ndarray, np.ndarray]:
        """States of ``agents`` (M,) int rows at whole steps ``steps`` (M,) int: the samples
        themselves (the first sample for steps at or before it), ``(x (M, 3), v (M, 3))``.

        Equals ``at(agents, steps * dt)`` bit for bit (:func:`interpolate` returns the sample on a
        sample time) without its interpolation: the simulator's query when every delay is a whole
        number of steps (:func:`query_time`)."""
        if self._newest is None or self._first_k is None:
            raise UsageError("t: the history holds no sample yet")
        agents = np.asarray(agents, dtype=np.intp)
        steps = np.asarray(steps, dtype=np.int64)
        if steps.max() > self._newest:
            raise UsageError(f"steps: {int(steps.max())} is beyond the newest step {self._newest}")
        before = steps <= self._first_k
        if np.any(steps[~before] < self._newest - self._cap + 1):
            raise UsageError(f"steps: a query reaches older than the ring holds ({self._cap} steps)")
        slots = np.maximum(steps, self._first_k) % self._cap
        x, v = self._x[slots, agents], self._v[slots, agents]
        if before.any():
            x = np.where(before[:, None], self._first_x[agents], x)
            v = np.where(before[:, None], self._first_v[agents], v)
        return x, v
