"""Time steppers for ``D^a y = f(t, y)``, Caputo, 0 < a < 1, ``y(0) = y0``.

Samples of any shape; time ``t_n = n * dt``.

GLStepper (explicit Grunwald-Letnikov with the Caputo correction, order 1)
=========================================================================

GL applied to ``y - y0`` and summed by parts: with ``c_k = Gamma(k+beta)/
(Gamma(beta) k!)``, ``beta = 1 - a`` (the partial sums of the GL weights
``(-1)**k C(a, k)``; ``c_0 = 1``) and ``dy_j = y_j - y_{j-1}``::

    dy_{n+1} = dt**a * f_n - sum_{k=1}^{n} c_k dy_{n+1-k}
    y_{n+1}  = y_n + dy_{n+1}

where the caller supplies ``f_n = f(t_n, y_n)`` (so a control loop can
compute it from measured data). The history sum uses the memory backend
(``soe``: lags ``k >= n_near`` through :func:`~.soe.build_soe_gl`).

PIStepper (product-integration PECE of Diethelm, Ford & Freed 2002)
==================================================================

``y(t) = y0 + I^a f(., y)(t)``. Predictor: product rectangle rule (``f``
constant ``f_j`` on each step), corrector: product trapezoid (``f`` linear
between grid values), ``f_{n+1}`` re-evaluated at the corrected value::

    yP      = y0 + ( dt**a R_0 f_n + sum_{m>=1} dt**a R_m f_{n-m} )
    y_{n+1} = y0 + ( (dt**a A_0 f_n + dt**a B_0 f(t_{n+1}, yP))
                     + sum_{m>=1} dt**a (A_m f_{n-m} + B_m f_{n+1-m}) )
    f_{n+1} = f(t_{n+1}, y_{n+1})

Error ``O(dt**min(2, 1+a))`` for smooth solutions (DFF 2004); on
``D^0.9 y = -y`` ~1.9 (SPEC section 7: 1.2e-7 at dt = 1e-3 over 60 s).

Bad input raises ConfigError naming the argument; a non-finite ``f`` value
raises ConfigError naming ``f``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import ConfigError
from ._checks import all_finite, as_sample, check_dt, check_order, check_sample
from .kernels import exp_libm
from .memory import FullHistory, History, ShortMemory, SOEHistory, resolve_memory, short_history
from .operators import make_rl_history
from .soe import build_soe_gl, gl_history_weights

__all__ = ["GLStepper", "PIStepper"]


def _gl_history(order: float, dt: float, shape: tuple, memory, tol: float, horizon: float) -> History:
    beta = 1.0 - order

    def weights(m0: int, m1: int) -> np.ndarray:
        return gl_history_weights(beta, np.arange(m0, m1))[None, :]

    if memory == "full":
        return FullHistory(weights, 1, shape)
    if isinstance(memory, ShortMemory):
        return short_history(weights(0, memory.steps(dt)), shape)
    table = build_soe_gl(beta, dt, horizon, tol)
    z = table.rates * dt
    entry = (table.weights * exp_libm(-z * table.n_near))[None, :]
    return SOEHistory(weights(0, table.n_near), exp_libm(-z), entry, shape)


class _Stepper:
    """Shared plumbing of the steppers: y, n, state dicts."""

    _keys: tuple = ()

    @property
    def n(self) -> int:
        """Steps taken."""
        return self._n

    @property
    def t(self) -> float:
        """Current time ``n * dt`` (s)."""
        return self._n * self.dt

    @property
    def y(self) -> np.ndarray:
        """Current solution ``y_n`` (a copy), shape of y0."""
        return self._y.copy()

    def _histories(self) -> tuple:
        raise NotImplementedError  # pragma: no cover

    @property
    def n_exponentials(self) -> int:
        """Number of exponential modes of the memory (0 for full and short)."""
        return self._histories()[0].n_exponentials

    def reset(self) -> None:
        """Back to ``t = 0``, ``y = y0``."""
        self._n = 0
        self._y = self.y0.copy()
        self._f: np.ndarray | None = None
        for h in self._histories():
            h.reset()

    def get_state(self) -> dict:
        """A deep copy of everything that evolves."""
        return {
            "n": self._n,
            "y": self._y.copy(),
            "f": None if self._f is None else self._f.copy(),
            "histories": [h.get_state() for h in self._histories()],
        }

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` dict (bit-identical continuation)."""
        if not isinstance(state, dict):
            raise ConfigError(f"state must be a dict from get_state(), got {type(state).__name__}")
        for key in ("n", "y", "f", "histories"):
            if key not in state:
                raise ConfigError(f"state is missing key {key!r}")
        hs = self._histories()
        if len(state["histories"]) != len(hs):
            raise ConfigError(f"state['histories'] has {len(state['histories'])} entries, expected {len(hs)}")
        y = check_sample(state["y"], self.shape, "state['y']")
        f = None if state["f"] is None else check_sample(state["f"], self.shape, "state['f']")
        for h, s in zip(hs, state["histories"]):
            h.set_state(s)
        self._y, self._f, self._n = y, f, int(state["n"])


class GLStepper(_Stepper):
    """Explicit GL stepper for ``D^a y = f`` (Caputo), first order.

    Args:
        order: a in (0, 1).
        dt: step (s), finite > 0.
        y0: initial value, any shape (fixes the sample shape).
        memory: ``"soe"`` (default), ``"full"`` or ``ShortMemory(window_s)``.
        tol, horizon: SOE table parameters.
    """

    def __init__(
        self, order: float, dt: float, y0: object, memory: object = "soe", tol: float = 1e-10, horizon: float = 3600.0
    ):
        self.order = check_order(order, "order", upper_inclusive=False)
        self.dt = check_dt(dt)
        self.y0 = check_sample(y0, np.shape(y0), "y0")
        self.shape = self.y0.shape
        self.memory = resolve_memory(memory)
        self._hist = _gl_history(self.order, self.dt, self.shape, self.memory, tol, horizon)
        self._dta = self.dt**self.order
        self.reset()

    def _histories(self) -> tuple:
        return (self._hist,)

    def step(self, f_n: object) -> np.ndarray:
        """Advance with ``f_n = f(t_n, y_n)``; returns ``y_{n+1}``."""
        f = as_sample(f_n, self.shape, "f_n")
        dy = np.asarray(self._dta * f - self._hist.lagged())
        if not all_finite(dy):  # a NaN/Inf f_n makes dy non-finite
            check_sample(f, self.shape, "f_n")
        slot = self._hist.record_slot()
        slot[0] = dy.reshape(-1)
        self._hist.commit_slot()
        self._y = np.asarray(self._y + dy)
        self._n += 1
        return self._y.copy()


class PIStepper(_Stepper):
    """Second-order product-integration predictor-corrector (PECE).

    Args:
        order: a in (0, 1).
        dt: step (s), finite > 0.
        y0: initial value, any shape.
        f: ``f(t, y) -> array`` of y's shape (t in s).
        memory: ``"soe"`` (default), ``"full"`` or ``ShortMemory(window_s)``.
        tol, horizon: SOE table parameters (one table of order a serves both).
    """

    def __init__(
        self,
        order: float,
        dt: float,
        y0: object,
        f: Callable,
        memory: object = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        self.order = check_order(order, "order", upper_inclusive=False)
        self.dt = check_dt(dt)
        self.y0 = check_sample(y0, np.shape(y0), "y0")
        self.shape = self.y0.shape
        if not callable(f):
            raise ConfigError(f"f must be callable f(t, y), got {type(f).__name__}")
        self.f = f
        self.memory = resolve_memory(memory)
        args = (self.order, self.dt, self.shape, self.memory, tol, horizon)
        self._corr, self._wc = make_rl_history("trapezoid", *args)
        self._pred, self._wp = make_rl_history("rectangle", *args)
        self.reset()

    def _histories(self) -> tuple:
        return (self._corr, self._pred)

    def _eval(self, k: int, y: np.ndarray) -> np.ndarray:
        v = as_sample(self.f(k * self.dt, y), self.shape, "f(t, y)")
        return v if all_finite(v) else check_sample(v, self.shape, "f(t, y)")

    def step(self) -> np.ndarray:
        """Advance one step; returns ``y_{n+1}``."""
        if self._f is None:
            self._f = self._eval(0, self._y)
        fn, k1 = self._f, self._n + 1
        yp = np.asarray(self.y0 + (self._wp[0] * fn + self._pred.lagged()))
        fp = self._eval(k1, yp)
        y1 = np.asarray(self.y0 + ((self._wc[0] * fn + self._wc[1] * fp) + self._corr.lagged()))
        f1 = self._eval(k1, y1)
        self._pred.commit(fn)
        self._corr.commit(fn, f1)
        self._y, self._f, self._n = y1, f1, k1
        return y1.copy()
