"""History backends: how a fractional operator sums over its past.

Every operator of this package reduces its memory to one discrete
convolution over *records* (one record per step, with ``C`` channels, each an
array of the operator's sample shape)::

    lagged(n) = sum_{m=1}^{n} sum_{c=0}^{C-1} W_c[m] * r_c[n-m]

``lagged`` is evaluated *before* the next record ``r[n]`` is committed: the
newest committed record has lag 1, and the caller adds its own lag-0 term
``sum_c W_c[0] * r_c[n]``. Three backends compute it:

``full``   exact sum over the whole history (cost and memory grow with n).
``soe``    (default) lags ``1 <= m < n_near`` exact; lags ``m >= n_near``
           through ``L`` exponential modes, ``W_c[m] ~ sum_l C[c,l]
           exp(-z_l m)``, updated recursively (cost flat in n).
``short``  only the last ``window`` lags (a :class:`ShortMemory`). BIASED,
           not merely less accurate: the error does not shrink with the step.
           SPEC section 7 measured, for short-memory GL on ``y`` itself and
           ``D^0.9 y = -y`` with a 5 s window, an error of 2.1e-2 at every step
           size and ``y(60)`` 9x too large. Our short memory drops old
           *increments* (GLStepper's Caputo form) and is biased the other way:
           measured here (GLStepper, 5 s window) the max error on [0, 60] is
           1.46e-2 at h = 0.02, 0.01 and 0.005 alike, and ``y(60)`` is ~1.6e-14
           instead of 2.75e-3 (the algebraic tail is lost, y decays
           exponentially). Never a default; ask for it by name.

The ``soe`` backend, exactly (this is the C contract; ``Wn[c][p] = W_c[p]``
near weights, ``E[l] = exp(-z_l)``, ``F[c][l] = C[c][l] * exp(-z_l*n_near)``)::

    state:  buf[c][p], p = 0 .. n_near-2   record with next lag p+1 (zeros at start)
            H[l],      l = 0 .. L-1        modes, next lags >= n_near (zeros at start)
    lagged: S = 0
            for p = 0 .. n_near-2:  T = 0; for c: T = T + Wn[c][p+1]*buf[c][p];  S = S + T
            for l = 0 .. L-1:       S = S + H[l]
            lagged = S
    commit(r):  out = buf[.][n_near-2]   (or r itself when n_near == 1)
                for l: X = 0; for c: X = X + F[c][l]*out[c];  H[l] = E[l]*H[l] + X
                shift buf one place towards larger p; buf[.][0] = r

(each ``T``/``X`` starts as ``0 +`` its first product, i.e. equals it).
Every operation is elementwise over the sample shape; sums run along the last
(contiguous) axis sequentially (``cumsum``), so a row computed in a batch is
bit-identical to the same row computed alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Union

import numpy as np

from ..errors import ConfigError

__all__ = [
    "ShortMemory",
    "MemorySpec",
    "resolve_memory",
    "History",
    "FullHistory",
    "SOEHistory",
    "short_history",
]


@dataclass(frozen=True)
class ShortMemory:
    """Short (windowed) memory: keep only lags ``m * dt < window_s``.

    BIASED: the discarded tail of a fractional kernel is not small, and the
    error does not shrink with the step (numbers in the module docstring:
    ``D^0.9 y = -y`` with ``window_s = 5``: max error 1.46e-2 at every h
    here; SPEC section 7: 2.1e-2 and ``y(60)`` 9x too large for GL on y).
    Exists for comparisons only.

    Fields:
        window_s: window length (s), > 0; ``max(1, round(window_s/dt))`` lags.
    """

    window_s: float

    def __post_init__(self) -> None:
        w = self.window_s
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
            raise ConfigError(f"ShortMemory.window_s must be a finite number > 0 s, got {w!r}")

    def steps(self, dt: float) -> int:
        """Number of lags kept at step ``dt``."""
        return max(1, int(round(self.window_s / dt)))


MemorySpec = Union[str, ShortMemory]
"""``"full"``, ``"soe"`` or a :class:`ShortMemory`."""


def resolve_memory(memory: object, name: str = "memory") -> MemorySpec:
    """Validate a memory spec; ConfigError naming ``name`` if it is none of the three."""
    if isinstance(memory, ShortMemory):
        return memory
    if isinstance(memory, str) and memory in ("full", "soe"):
        return memory
    raise ConfigError(
        f"{name} must be 'full', 'soe' or ShortMemory(window_s=...), got {memory!r}"
        + (" (short memory is biased: pass ShortMemory(window_s=...) explicitly)" if memory == "short" else "")
    )


def _seqsum(terms: np.ndarray) -> np.ndarray:
    """Sequential sum along the last axis (((0 + t0) + t1) + ...); zeros if empty."""
    if terms.shape[-1] == 0:
        return np.zeros(terms.shape[:-1])
    return np.cumsum(terms, axis=-1)[..., -1]


class History:
    """Interface of the backends: ``lagged()``, ``commit(*records)``, state."""

    n_exponentials: int = 0

    @property
    def n(self) -> int:
        """Number of committed records."""
        raise NotImplementedError

    def lagged(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def commit(self, *records: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def get_state(self) -> dict:  # pragma: no cover - interface
        raise NotImplementedError

    def set_state(self, state: dict) -> None:  # pragma: no cover - interface
        raise NotImplementedError


def _state_array(state: dict, key: str, shape: tuple) -> np.ndarray:
    try:
        a = np.array(state[key], dtype=float, copy=True)
    except KeyError:
        raise ConfigError(f"state is missing key {key!r}") from None
    if a.shape != shape:
        raise ConfigError(f"state[{key!r}] has shape {a.shape}, expected {shape}")
    return a


class FullHistory(History):
    """Exact sum over the whole history.

    Args:
        weights: ``weights(m_start, m_stop) -> (C, m_stop - m_start)`` lag weights.
        channels: C.
        shape: sample shape.

    ``lagged`` multiplies the chronological records by the lag weights
    (channel 0 first, then ``+`` channel 1, ...) and sums with numpy's
    pairwise summation along the last, contiguous axis (per row, so
    batch-independent). Cost O(n) per step. Weights are stored reversed
    (``Wrev[cap-1-m] = W[m]``) so that the slice matching the chronological
    records has a positive stride.
    """

    def __init__(self, weights: Callable[[int, int], np.ndarray], channels: int, shape: tuple):
        self._wfn = weights
        self._C = channels
        self._shape = tuple(shape)
        self._P = int(np.prod(self._shape, dtype=np.int64))
        self._Wfwd = np.zeros((channels, 0))
        self._Wrev = np.zeros((channels, 0))
        self.reset()

    @property
    def n(self) -> int:
        return self._n

    def reset(self) -> None:
        self._n = 0
        self._rec = np.zeros((self._C, self._P, 64))
        self._tmp = np.zeros((2, self._P, 64))

    def _ensure(self, cap: int) -> None:
        if self._Wfwd.shape[1] < cap:
            new = max(cap, 2 * self._Wfwd.shape[1], 64)
            self._Wfwd = np.concatenate([self._Wfwd, self._wfn(self._Wfwd.shape[1], new)], axis=1)
            self._Wrev = np.ascontiguousarray(self._Wfwd[:, ::-1])
        if self._rec.shape[-1] < cap:
            new = max(cap, 2 * self._rec.shape[-1])
            rec = np.zeros((self._C, self._P, new))
            rec[..., : self._n] = self._rec[..., : self._n]
            self._rec = rec
            self._tmp = np.zeros((2, self._P, new))

    def lagged(self) -> np.ndarray:
        n = self._n
        if n == 0:
            return np.zeros(self._shape)
        self._ensure(n + 1)
        top = self._Wrev.shape[1] - 1
        acc, t = self._tmp[0, :, :n], self._tmp[1, :, :n]
        np.multiply(self._rec[0, :, :n], self._Wrev[0, top - n : top], out=acc)  # record j has lag n - j
        for c in range(1, self._C):
            np.multiply(self._rec[c, :, :n], self._Wrev[c, top - n : top], out=t)
            acc += t
        return np.add.reduce(acc, axis=-1).reshape(self._shape)

    def commit(self, *records: np.ndarray) -> None:
        self._ensure(self._n + 1)
        for c, r in enumerate(records):
            self._rec[c, :, self._n] = np.reshape(r, self._P)
        self._n += 1

    def get_state(self) -> dict:
        rec = self._rec[..., : self._n].reshape((self._C,) + self._shape + (self._n,))
        return {"n": self._n, "records": rec.copy()}

    def set_state(self, state: dict) -> None:
        n = state.get("n")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ConfigError(f"state['n'] must be an integer >= 0, got {n!r}")
        n = int(n)
        rec = _state_array(state, "records", (self._C,) + self._shape + (n,))
        self.reset()
        self._ensure(n + 1)
        self._rec[..., :n] = rec.reshape(self._C, self._P, n)
        self._n = n


class SOEHistory(History):
    """Near field exact, far field through exponential modes (module docstring).

    Args:
        near: (C, n_near) near weights ``W_c[m]``, m = 0..n_near-1 (column 0 is
            the caller's lag-0 weight; it is not used here).
        decay: (L,) ``E_l = exp(-z_l)``.
        entry: (C, L) ``F[c,l] = C[c,l] exp(-z_l n_near)``; L may be 0 (then
            lags >= n_near are dropped: that is the short memory).
        shape: sample shape.

    Implementation: samples are flattened to (P,) and stored lag-first. The
    near records live in a doubled ring (each record is written at ``pos``
    and ``pos + M``, ``M = n_near - 1``) so that ``ring[pos:pos+M]`` is the
    buffer in lag order without shifting; the modes live in the tail of one
    work array ``[T_1 .. T_M, H_0 .. H_{L-1}]`` (M + L, P) that a single
    sequential ``cumsum`` along axis 0 reduces (cumsum is sequential for any
    P, so a row does not depend on the batch). Values are those of the module
    docstring's equations.
    """

    def __init__(self, near: np.ndarray, decay: np.ndarray, entry: np.ndarray, shape: tuple):
        near = np.asarray(near, dtype=float)
        self._C, self._nn = near.shape
        self._M = self._nn - 1
        self._Wn = near[:, 1:, None].copy()  # (C, M, 1): weights of buffer positions p
        self._E = np.asarray(decay, dtype=float)[:, None].copy()  # (L, 1)
        self._F = np.asarray(entry, dtype=float)[:, :, None].copy()  # (C, L, 1)
        self._shape = tuple(shape)
        self._P = int(np.prod(self._shape, dtype=np.int64))
        self.n_exponentials = int(self._E.shape[0])
        self.reset()

    @property
    def n(self) -> int:
        return self._n

    @property
    def n_near(self) -> int:
        """Lags below this are exact."""
        return self._nn

    def reset(self) -> None:
        M, L, P, C = self._M, self.n_exponentials, self._P, self._C
        self._n = 0
        self._pos = 0
        # internal layout: lag/mode index first, flattened sample last (P,)
        self._ring = np.zeros((C, 2 * M, P))
        self._work = np.zeros((M + L, P))
        self._cs = np.empty_like(self._work)
        self._tmpCM = np.empty((C, M, P))
        self._tmpCL = np.empty((C, L, P))
        self._tmpL = np.empty((L, P))

    def _buf(self, c: int) -> np.ndarray:
        return self._ring[c, self._pos : self._pos + self._M]

    def _channel_sum(self, terms: np.ndarray, out: np.ndarray) -> None:
        # T = ((terms[0] + terms[1]) + terms[2]) ...
        if self._C == 1:
            out[...] = terms[0]
            return
        np.add(terms[0], terms[1], out=out)
        for c in range(2, self._C):
            out += terms[c]

    def lagged(self) -> np.ndarray:
        M = self._M
        if self._work.shape[0] == 0:
            return np.zeros(self._shape)
        if M:
            np.multiply(self._Wn, self._ring[:, self._pos : self._pos + M], out=self._tmpCM)
            self._channel_sum(self._tmpCM, self._work[:M])
        self._work.cumsum(axis=0, out=self._cs)
        return self._cs[-1].copy().reshape(self._shape)

    def commit(self, *records: np.ndarray) -> None:
        M = self._M
        if M:
            new = (self._pos - 1) % M
            out = self._ring[:, new]  # (C, P): lag M -> far field (read before overwrite)
        else:
            out = np.stack([np.asarray(r, dtype=float).reshape(self._P) for r in records])
        if self.n_exponentials:
            np.multiply(self._F, out[:, None, :], out=self._tmpCL)
            self._channel_sum(self._tmpCL, self._tmpL)
            H = self._work[M:]
            H *= self._E
            H += self._tmpL
        if M:
            ring = self._ring
            for c, r in enumerate(records):
                flat = r.reshape(self._P)
                ring[c, new] = flat
                ring[c, new + M] = flat
            self._pos = new
        self._n += 1

    def get_state(self) -> dict:
        M = self._M
        buf = np.stack([self._buf(c) for c in range(self._C)])  # (C, M, P)
        buf = np.moveaxis(buf, 1, -1).reshape((self._C,) + self._shape + (M,))
        modes = np.moveaxis(self._work[M:], 0, -1).reshape(self._shape + (self.n_exponentials,))
        return {"n": self._n, "buf": buf.copy(), "modes": modes.copy()}

    def set_state(self, state: dict) -> None:
        n = state.get("n")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ConfigError(f"state['n'] must be an integer >= 0, got {n!r}")
        M, L, P = self._M, self.n_exponentials, self._P
        buf = _state_array(state, "buf", (self._C,) + self._shape + (M,))
        H = _state_array(state, "modes", self._shape + (L,))
        flat = np.moveaxis(buf.reshape(self._C, P, M), -1, 1)  # (C, M, P)
        self._pos = 0
        self._ring[:, :M] = flat
        self._ring[:, M:] = flat
        self._work[M:] = H.reshape(P, L).T
        self._n = int(n)


def short_history(near: np.ndarray, shape: tuple) -> SOEHistory:
    """Short memory: the near field only (lags ``>= near.shape[1]`` dropped). Biased."""
    C = np.asarray(near).shape[0]
    return SOEHistory(near, np.zeros(0), np.zeros((C, 0)), shape)
