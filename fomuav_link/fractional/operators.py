"""Online fractional operators: one new sample per step, samples of any shape.

``RLIntegral`` is the Riemann-Liouville integral ``I^b g(t) = 1/Gamma(b)
int_0^t (t - tau)**(b-1) g(tau) dtau`` (0 < b <= 1; ``b = 0`` is the identity
``I^0 g = g``, the limit b -> 0, so that the article's ``D^(a-1) = I^(1-a)``
covers the integer order a = 1). ``CaputoDerivative`` is ``D^a y = I^(1-a)[y']``
(0 < a <= 1; ``a = 1`` is the backward difference, the L1 scheme's limit).
Time is ``t_n = n * dt``.

RLIntegral: the exact update (C contract)
=========================================

The integrand is linear on each step ``[t_j, t_{j+1}]``, from ``a_j``
(start value) to ``b_j`` (end value); ``a_{j+1}`` may differ from ``b_j``
(zero-order-hold inputs). Product-integration trapezoid (exact for such
integrands)::

    I(t_{n+1}) = sum_{m=0}^{n} ( Wa[m] * a_{n-m} + Wb[m] * b_{n-m} )
    Wa[m] = dt**b * A_m,  Wb[m] = dt**b * B_m       (A_m, B_m: kernels.trapezoid_weights)

With ``memory="soe"`` (default) and the table ``T = build_soe(b, dt,
horizon, tol)`` (``L = T.size``, ``n_near = T.n_near``, rates ``s_l``,
weights ``w_l``), precompute, for l = 0..L-1::

    z_l    = s_l * dt
    E_l    = exp(-z_l)
    Fa_l   = ((w_l * dt) * phi_start(z_l)) * exp(-z_l * n_near)
    Fb_l   = ((w_l * dt) * phi_end(z_l))   * exp(-z_l * n_near)

(``phi_start(z) = int_0^1 e^{-zr} r dr``, ``phi_end(z) = int_0^1 e^{-zr}
(1-r) dr``, formulas in kernels.py: the closed-form integral of
``exp(-s (t - tau))`` times the linear interpolant over one step). State:
near buffers ``bufa[p], bufb[p]`` (p = 0..n_near-2, the interval with lag
p+1 at the next output, zeros initially) and modes ``H[l]`` (zeros). One
call ``step(a, b)`` (the interval ``[t_n, t_{n+1}]``) does, in this order::

    T0   = Wa[0]*a + Wb[0]*b
    S    = 0
    for p = 0..n_near-2:  S = S + (Wa[p+1]*bufa[p] + Wb[p+1]*bufb[p])
    for l = 0..L-1:       S = S + H[l]
    out  = T0 + S                                  <- returned: I at t_{n+1}
    (oa, ob) = (bufa[n_near-2], bufb[n_near-2])    (or (a, b) if n_near == 1)
    for l:  H[l] = E_l*H[l] + (Fa_l*oa + Fb_l*ob)
    for p = n_near-2 .. 1:  bufa[p] = bufa[p-1];  bufb[p] = bufb[p-1]
    bufa[0] = a;  bufb[0] = b

(So ``H[l]`` holds ``int exp(-s_l (t_{n+1} - tau)) g(tau) dtau`` over the
intervals with lag >= n_near at the next output.) The sum S starts from
0.0 and runs in the index order shown (one sequential sum, near terms then
modes); all arithmetic is IEEE double, elementwise per component (compile C
with ``-ffp-contract=off``: no fused multiply-add).
Every ``exp``, ``expm1`` and ``pow`` on this path (near weights, ``E_l``,
``Fa_l``, ``Fb_l``) is libm's, called through Python's ``math`` (never numpy's
SIMD versions), and ``Gamma`` is libm's ``tgamma`` called through ctypes
(``_libm.py``: CPython's ``math.gamma`` is its own code), so a C
transcription reproduces the operator bit for bit; ``tests/fractional``
holds such a scalar transcription.
``memory="full"`` evaluates the first line exactly (numpy pairwise sum over
the history); ``ShortMemory`` keeps only lags < its window (biased).
Order ``b == 1`` is the plain trapezoid running sum
``I(t_{n+1}) = I(t_n) + ((0.5*dt)*a + (0.5*dt)*b)`` whatever the memory;
order ``b == 0`` returns the integrand's end value ``b`` (``push(g)``: ``g``
itself, also for the first sample), no memory.

``push(g)``: the first call stores ``g`` as ``g_0`` and returns zeros (I at
t_0 = 0); each later call is ``step(previous sample, g)``.

CaputoDerivative (L1 scheme, order 2-a)
=======================================

``D^a y(t_n) ~ sum_{m=0}^{n-1} dt**(-a) R_m (y_{n-m} - y_{n-m-1})`` with
``R_m = rectangle weights of b = 1 - a`` (= L1 weights): the RL integral of
order ``1-a`` of the piecewise-constant derivative. Order ``a == 1`` is its
limit (``R_0 = 1``, ``R_m = 0`` for m >= 1): ``(y_n - y_{n-1}) / dt``, no memory. The SOE far field uses
``build_soe(1-a, dt, horizon, tol)`` with entry coefficients
``F_l = (w_l * phi_const(z_l)) * exp(-z_l * n_near)`` on the record
``dy = y_n - y_{n-1}``, same update as above with one channel.

Bad input (order, dt, shape, NaN/Inf samples) raises ConfigError naming it.
"""

from __future__ import annotations

import functools

import numpy as np

from ..errors import ConfigError
from ._checks import all_finite, as_sample, check_dt, check_order, check_sample, check_shape
from .kernels import exp_libm, phi_const, phi_end, phi_start, rectangle_weights, trapezoid_weights
from .memory import FullHistory, History, ShortMemory, SOEHistory, resolve_memory, short_history
from .soe import build_soe

__all__ = ["RLIntegral", "CaputoDerivative"]


def _near_count(memory, n_near: int, dt: float) -> int:
    return memory.steps(dt) if isinstance(memory, ShortMemory) else n_near


def make_rl_history(
    kind: str, order: float, dt: float, shape: tuple, memory, tol: float, horizon: float
) -> tuple[History, np.ndarray]:
    """History backend of an RL-type convolution of order ``order`` in (0, 1).

    ``kind``: ``"trapezoid"`` (2 channels: interval start and end values,
    weights ``dt**b (A_m, B_m)``, modes ``w dt (phi_start, phi_end)``),
    ``"rectangle"`` (1 channel: a constant per interval, ``dt**b R_m``,
    ``w dt phi_const``) or ``"l1"`` (1 channel: the increment of ``y`` over
    the interval, ``dt**b/dt R_m``, ``w phi_const``). Returns the backend and
    the (C,) lag-0 weights.
    """
    if memory == "full":
        hist: History = FullHistory(
            functools.partial(_weights, kind, order, dt), 2 if kind == "trapezoid" else 1, shape
        )
        return hist, _weights(kind, order, dt, 0, 1)[:, 0]
    if isinstance(memory, ShortMemory):
        near = _weights(kind, order, dt, 0, memory.steps(dt))
        return short_history(near, shape), near[:, 0]
    near, decay, entry = _soe_coefficients(kind, order, dt, tol, horizon)
    return SOEHistory(near, decay, entry, shape), near[:, 0]


def _weights(kind: str, order: float, dt: float, m0: int, m1: int) -> np.ndarray:
    """(C, m1 - m0) convolution weights of lags m0..m1-1 (see :func:`make_rl_history`)."""
    scale = dt**order
    if kind == "trapezoid":
        A, B = trapezoid_weights(order, m0, m1)
        return np.stack([scale * A, scale * B])
    R = rectangle_weights(order, m0, m1)
    return (scale * R if kind == "rectangle" else (scale / dt) * R)[None, :]


@functools.lru_cache(maxsize=64)
def _soe_coefficients(kind: str, order: float, dt: float, tol: float, horizon: float):
    """(near weights, decays, entry weights) of an SOE history, read-only. Cached: a process
    builds many operators of one order and step (each vehicle's plant, each follower's laws),
    and the table is a pure function of these arguments (the same bits every time)."""
    table = build_soe(order, dt, horizon, tol)
    z = table.rates * dt
    damp = exp_libm(-z * table.n_near)
    if kind == "trapezoid":
        wd = table.weights * dt
        entry = np.stack([(wd * phi_start(z)) * damp, (wd * phi_end(z)) * damp])
    elif kind == "rectangle":
        entry = (((table.weights * dt) * phi_const(z)) * damp)[None, :]
    else:
        entry = ((table.weights * phi_const(z)) * damp)[None, :]
    out = (_weights(kind, order, dt, 0, table.n_near), exp_libm(-z), entry)
    for a in out:
        a.flags.writeable = False
    return out


class _KernelIO:
    """Fixed input/output buffers of one operator for the C kernel, with their addresses
    (taking an array's address costs more than copying a few numbers into a fixed one)."""

    __slots__ = ("a", "b", "out", "pa", "pb", "pout")

    def __init__(self, shape: tuple):
        self.a, self.b, self.out = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.pa, self.pb, self.pout = self.a.ctypes.data, self.b.ctypes.data, self.out.ctypes.data


class _Online:
    """Shared plumbing: step count, last sample, history backend, state dicts."""

    shape: tuple
    _hist: History | None
    _io: _KernelIO | None = None

    def _make_io(self) -> _KernelIO:
        self._io = _KernelIO(self.shape)
        return self._io

    @property
    def n(self) -> int:
        """Steps taken."""
        return self._n

    @property
    def n_exponentials(self) -> int:
        """Number of exponential modes (0 for full and short memory)."""
        return 0 if self._hist is None else self._hist.n_exponentials

    def reset(self) -> None:
        """Back to t = 0 with no history."""
        self._n = 0
        self._last: np.ndarray | None = None
        self._sum = np.zeros(self.shape)
        if self._hist is not None:
            self._hist.reset()

    def get_state(self) -> dict:
        """A deep copy of everything that evolves."""
        return {
            "n": self._n,
            "last": None if self._last is None else self._last.copy(),
            "sum": self._sum.copy(),
            "history": None if self._hist is None else self._hist.get_state(),
        }

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` dict (bit-identical continuation)."""
        if not isinstance(state, dict):
            raise ConfigError(f"state must be a dict from get_state(), got {type(state).__name__}")
        for key in ("n", "last", "sum", "history"):
            if key not in state:
                raise ConfigError(f"state is missing key {key!r}")
        last = state["last"]
        if last is not None:
            last = check_sample(last, self.shape, "state['last']")
        if self._hist is not None:
            if state["history"] is None:
                raise ConfigError("state['history'] is None but this operator has memory")
            self._hist.set_state(state["history"])
        self._sum = check_sample(state["sum"], self.shape, "state['sum']")
        self._last = last
        self._n = int(state["n"])


class RLIntegral(_Online):
    """Online RL integral ``I^order g`` by product-integration trapezoid.

    Args:
        order: b in [0, 1]; 1 is the plain trapezoid integral, 0 the identity.
        dt: step (s), finite > 0.
        shape: sample shape, e.g. ``()``, ``(3,)``, ``(n, 3)``.
        memory: ``"soe"`` (default), ``"full"`` or ``ShortMemory(window_s)``.
        tol: SOE relative kernel error (``"soe"`` only).
        horizon: longest lag (s) with controlled SOE error (``"soe"`` only).

    Outputs have the units of ``g`` times s**order and shape ``shape``.
    The exact update equations are in the module docstring.
    """

    def __init__(
        self, order: float, dt: float, shape: tuple, memory: object = "soe", tol: float = 1e-10, horizon: float = 3600.0
    ):
        self.order = check_order(order, "order", upper_inclusive=True, lower_inclusive=True)
        self.dt = check_dt(dt)
        self.shape = check_shape(shape)
        self.memory = resolve_memory(memory)
        self._hist = None
        self._half = 0.5 * self.dt
        if 0.0 < self.order < 1.0:
            self._hist, w0 = make_rl_history("trapezoid", self.order, self.dt, self.shape, self.memory, tol, horizon)
            self._w0a, self._w0b = float(w0[0]), float(w0[1])
        self.reset()

    def step(self, g_start: object, g_end: object) -> np.ndarray:
        """Integrate one step whose integrand runs linearly from g_start to g_end.

        Returns ``I^order g`` at ``t_{n+1}``, shape ``shape``.
        """
        a = as_sample(g_start, self.shape, "g_start")
        b = as_sample(g_end, self.shape, "g_end")
        return self._step(a, b, "g_start")

    def _step(self, a: np.ndarray, b: np.ndarray, a_name: str | None) -> np.ndarray:
        # a_name: how to name ``a`` if it is not finite (None: already checked); ``b`` is "g_end"
        # for step() and "g" for push(). A NaN/Inf input makes ``out`` non-finite (the lag-0
        # weights are > 0), so one check of ``out`` replaces two of the inputs.
        ck = self._hist.c_kernel() if isinstance(self._hist, SOEHistory) else None
        if ck is not None:  # the same update in C (csrc/fomuav_frac.c: fk_rl_step), one call
            io = self._io or self._make_io()
            np.copyto(io.a, a)
            np.copyto(io.b, b)
            if ck[0].rl_step(ck[1], self._w0a, self._w0b, io.pa, io.pb, io.pout):
                if a_name is not None:  # not finite: nothing committed yet; name the input
                    check_sample(a, self.shape, a_name)
                check_sample(b, self.shape, "g_end" if a_name is not None else "g")
                self._hist.commit(a, b)  # finite inputs, overflowing output: as numpy, go on
            self._n += 1
            self._last = b
            return io.out.copy()
        if self.order == 0.0:
            out = b.copy()
        elif self._hist is None:
            out = np.asarray(self._sum + (self._half * a + self._half * b))
        else:
            out = np.asarray((self._w0a * a + self._w0b * b) + self._hist.lagged())
        if not all_finite(out):
            if a_name is not None:
                check_sample(a, self.shape, a_name)
            check_sample(b, self.shape, "g_end" if a_name is not None else "g")
        if self._hist is None:
            self._sum = out
            out = out.copy()
        else:
            slot = self._hist.record_slot()
            slot[0] = a.reshape(-1)
            slot[1] = b.reshape(-1)
            self._hist.commit_slot()
        self._n += 1
        self._last = b
        return out

    def push(self, g: object) -> np.ndarray:
        """Add the sample at the next grid time; returns ``I^order g`` there."""
        x = as_sample(g, self.shape, "g")
        if self._last is None:
            self._last = check_sample(x, self.shape, "g")
            return x.copy() if self.order == 0.0 else np.zeros(self.shape)
        return self._step(self._last, x, None)

    @property
    def last(self) -> np.ndarray | None:
        """The last sample (the end value of the last step), None before the first."""
        return self._last

    def kernel_view(self) -> tuple[int, float, float] | None:
        """``(address of the FkSoe, w0a, w0b)`` when this operator steps on the C kernel with SOE
        memory (a kernel function may then take its step, see :meth:`stepped_elsewhere`), else
        None. The address is valid until the next ``reset`` or ``set_state``."""
        ck = self._hist.c_kernel() if isinstance(self._hist, SOEHistory) else None
        return None if ck is None else (ck[1], self._w0a, self._w0b)

    def stepped_elsewhere(self, g_end: np.ndarray) -> None:
        """A kernel function took this operator's step through :meth:`kernel_view` (it committed
        the record ``(last, g_end)`` as ``fk_rl_step`` does): count it and keep ``g_end`` (copied)."""
        self._n += 1
        self._last = np.array(g_end, dtype=np.float64)


class CaputoDerivative(_Online):
    """Online Caputo derivative ``D^order y`` by the L1 scheme (order 2-a).

    Args:
        order: a in (0, 1]; 1 is the backward difference.
        dt: step (s), finite > 0.
        shape: sample shape.
        memory: ``"soe"`` (default), ``"full"`` or ``ShortMemory(window_s)``.
        tol, horizon: SOE table parameters (kernel of order 1 - a).

    ``push(y)`` returns ``D^a y`` at the time of the sample (zeros for the
    first sample), units of y per s**a, shape ``shape``.
    """

    def __init__(
        self, order: float, dt: float, shape: tuple, memory: object = "soe", tol: float = 1e-10, horizon: float = 3600.0
    ):
        self.order = check_order(order, "order", upper_inclusive=True)
        self.dt = check_dt(dt)
        self.shape = check_shape(shape)
        self.memory = resolve_memory(memory)
        self._hist = None
        if self.order < 1.0:
            self._hist, self._w0 = make_rl_history(
                "l1", 1.0 - self.order, self.dt, self.shape, self.memory, tol, horizon
            )
        self._w0c = float(self._w0[0]) if self._hist is not None else 0.0
        self.reset()

    def push(self, y: object) -> np.ndarray:
        """Add the sample at the next grid time; returns ``D^a y`` there."""
        x = as_sample(y, self.shape, "y")
        if self._last is None:
            self._last = check_sample(x, self.shape, "y")
            return np.zeros(self.shape)
        ck = self._hist.c_kernel() if isinstance(self._hist, SOEHistory) else None
        if ck is not None:  # the same update in C (csrc/fomuav_frac.c: fk_l1_step), one call
            io = self._io or self._make_io()
            np.copyto(io.a, x)
            np.copyto(io.b, self._last)
            if ck[0].l1_step(ck[1], self._w0c, io.pa, io.pb, io.pout):
                check_sample(x, self.shape, "y")  # not finite: nothing committed; name the input
                self._hist.commit(np.asarray(x - self._last))
            self._last = x
            self._n += 1
            return io.out.copy()
        d = np.asarray(x - self._last)
        out = np.asarray(d / self.dt if self._hist is None else self._w0[0] * d + self._hist.lagged())
        if not all_finite(out):  # a NaN/Inf sample makes d, and out, non-finite
            check_sample(x, self.shape, "y")
        if self._hist is not None:
            slot = self._hist.record_slot()
            slot[0] = d.reshape(-1)
            self._hist.commit_slot()
        self._last = x
        self._n += 1
        return out
