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

(each ``T``/``X``, and ``S``, starts as ``0 +`` its first term, i.e. equals
it). Every operation is elementwise over the sample shape; the sum over
``p`` and ``l`` is one sequential reduction over the terms' leading axis
(:func:`sequential_rows`), so a row computed in a batch is bit-identical to
the same row computed alone. ("Shift buf" is implemented by moving a window
over a longer buffer; the values are those above.)
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ._ckernel import FkSoe, Kernel, kernel

__all__ = [
    "sequential_rows",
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


MemorySpec = str | ShortMemory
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


def sequential_rows(terms: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out = ((terms[0] + terms[1]) + terms[2]) + ...`` elementwise, for ``terms`` (K >= 1, P).

    ``np.add.reduce`` over the leading axis of a C-contiguous (K, P) array with P >= 2 walks the
    rows in order, adding row k to the accumulator row (the row axis is the outer loop of numpy's
    iterator); for P == 1 numpy would sum the single column pairwise, so that case goes through
    ``cumsum`` (always sequential). Both orders are checked against scalar loops in
    ``tests/fractional``. Returns ``out`` (P,).
    """
    if terms.shape[1] >= 2:
        return np.add.reduce(terms, axis=0, out=out)
    out[...] = np.cumsum(terms[:, 0])[-1]
    return out


class History:
    """Interface of the backends: ``lagged()``, ``commit(*records)``, state.

    The hot-path form of ``commit`` is ``record_slot()`` (a writable ``(C, P)`` view where the
    next record goes, flattened samples) followed by ``commit_slot()``; ``commit(*records)``
    copies the records into the slot and commits it.
    """

    n_exponentials: int = 0

    @property
    def n(self) -> int:
        """Number of committed records."""
        raise NotImplementedError

    def lagged(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def record_slot(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def commit_slot(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def commit(self, *records: np.ndarray) -> None:
        """Commit one record: ``records[c]`` (sample shape) of each channel c."""
        slot = self.record_slot()
        for c, r in enumerate(records):
            slot[c] = np.reshape(r, -1)
        self.commit_slot()

    def reset(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def forget(self, columns: np.ndarray) -> None:  # pragma: no cover - interface
        """Zero every stored record of the flattened sample ``columns`` (int array): from now on
        those entries behave as if their integrand had been 0 over the whole past."""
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


def _state_n(state: dict) -> int:
    n = state.get("n")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ConfigError(f"state['n'] must be an integer >= 0, got {n!r}")
    return int(n)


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

    def lagged(self, rows: int | None = None) -> np.ndarray:
        """The lagged sum, shape ``shape``; with ``rows`` only the first ``rows`` flattened
        entries are computed, the rest are zeros (each entry is its own sum)."""
        n = self._n
        if n == 0:
            return np.zeros(self._shape)
        self._ensure(n + 1)
        r = self._P if rows is None else rows
        out = np.zeros(self._P)
        k = kernel() if self._C <= 2 else None
        if k is not None:  # the same sum in C (csrc/fomuav_frac.c: fk_full_lagged)
            cap, W = self._rec.shape[-1], self._Wfwd
            w0 = W.ctypes.data
            w1 = w0 + 8 * W.shape[1] if self._C == 2 else w0
            k.full_lagged(
                self._C, r, n, self._rec.ctypes.data, self._P * cap, cap, 1, w0, w1, self._tmp.ctypes.data,
                out.ctypes.data,
            )  # fmt: skip
            return out.reshape(self._shape)
        top = self._Wrev.shape[1] - 1
        acc, t = self._tmp[0, :r, :n], self._tmp[1, :r, :n]
        np.multiply(self._rec[0, :r, :n], self._Wrev[0, top - n : top], out=acc)  # record j has lag n - j
        for c in range(1, self._C):
            np.multiply(self._rec[c, :r, :n], self._Wrev[c, top - n : top], out=t)
            acc += t
        out[:r] = np.add.reduce(acc, axis=-1)
        return out.reshape(self._shape)

    def record_slot(self) -> np.ndarray:
        self._ensure(self._n + 1)
        return self._rec[:, :, self._n]

    def commit_slot(self) -> None:
        self._n += 1

    def forget(self, columns: np.ndarray) -> None:
        self._rec[:, columns, :] = 0.0

    def get_state(self) -> dict:
        rec = self._rec[..., : self._n].reshape((self._C,) + self._shape + (self._n,))
        return {"n": self._n, "records": rec.copy()}

    def set_state(self, state: dict) -> None:
        n = _state_n(state)
        rec = _state_array(state, "records", (self._C,) + self._shape + (n,))
        self.reset()
        self._ensure(n + 1)
        self._rec[..., :n] = rec.reshape(self._C, self._P, n)
        self._n = n


_SPARE = 64  # free record slots below the near window before it is moved back up


class SOEHistory(History):
    """Near field exact, far field through exponential modes (module docstring).

    Args:
        near: (C, n_near) near weights ``W_c[m]``, m = 0..n_near-1 (column 0 is
            the caller's lag-0 weight; it is not used here).
        decay: (L,) ``E_l = exp(-z_l)``.
        entry: (C, L) ``F[c,l] = C[c,l] exp(-z_l n_near)``; L may be 0 (then
            lags >= n_near are dropped: that is the short memory).
        shape: sample shape.

    Implementation: samples are flattened to (P,). Records live slot-major in a
    buffer ``buf (R + M, C, P)`` (``M = n_near - 1``): ``buf[pos : pos + M]`` is
    the near buffer in lag order (lag 1 first), a new record goes to
    ``buf[pos - 1]`` and ``pos`` moves down; when no slot is left below, the
    window is copied back to the top (every R records, R >= 64), so a record
    is written once and nothing shifts. The modes live in the tail of one work
    array ``[T_1 .. T_M, H_0 .. H_{L-1}]`` (M + L, P) that one sequential
    reduction over its rows (:func:`sequential_rows`) sums, so a row does not
    depend on the batch. Values are those of the module docstring's equations.
    """

    def __init__(self, near: np.ndarray, decay: np.ndarray, entry: np.ndarray, shape: tuple):
        near = np.asarray(near, dtype=float)
        self._C, self._nn = near.shape
        self._M = self._nn - 1
        self._Wn = np.ascontiguousarray(near[:, 1:].T)[:, :, None]  # (M, C, 1): weight of lag p+1, channel c
        self._E = np.asarray(decay, dtype=float)[:, None].copy()  # (L, 1)
        # E repeated over the samples, (L, P): E*H as one contiguous product (the same products)
        self._F = np.asarray(entry, dtype=float)[:, :, None].copy()  # (C, L, 1)
        self._shape = tuple(shape)
        self._P = int(np.prod(self._shape, dtype=np.int64))
        self.n_exponentials = int(self._E.shape[0])
        self._R = max(_SPARE, self._M)
        self._Ef = np.ascontiguousarray(np.broadcast_to(self._E, (self.n_exponentials, self._P)))
        self._st = np.zeros(2, dtype=np.int64)  # [pos, n]: shared with the C kernel
        self.reset()

    @property
    def _pos(self) -> int:
        return int(self._st[0])

    @_pos.setter
    def _pos(self, value: int) -> None:
        self._st[0] = value

    @property
    def _n(self) -> int:
        return int(self._st[1])

    @_n.setter
    def _n(self, value: int) -> None:
        self._st[1] = value

    @property
    def n(self) -> int:
        return self._n

    def c_kernel(self) -> tuple[Kernel, int] | None:
        """The C kernel and the address of an ``FkSoe`` over this history's arrays (its layout is
        this class's), or None on the numpy path. Valid until the arrays are reallocated."""
        ctx = self._ctx
        if ctx is None:
            k = kernel()
            if k is None:
                ctx = self._ctx = (None, 0, None)
            else:
                M, P = self._M, self._P
                fk = FkSoe(
                    M, self._C, P, self.n_exponentials, self._R, self._buf.ctypes.data,
                    self._work.ctypes.data + 8 * M * P, self._Wn.ctypes.data, self._F.ctypes.data,
                    self._E.ctypes.data, self._st.ctypes.data,
                )  # fmt: skip
                ctx = self._ctx = (k, ctypes.addressof(fk), fk, self._S.ctypes.data)
        return None if ctx[0] is None else (ctx[0], ctx[1])

    @property
    def n_near(self) -> int:
        """Lags below this are exact."""
        return self._nn

    def reset(self) -> None:
        M, L, P, C = self._M, self.n_exponentials, self._P, self._C
        self._n = 0
        self._ctx: tuple | None = None  # c_kernel(): built on first use over these arrays
        self._buf = np.zeros((self._R + max(M, 1), C, P))  # M == 0: one scratch slot
        self._pos = self._R
        self._work = np.zeros((M + L, P))
        self._tmpM = np.empty((M, C, P))
        self._tmpCL = np.empty((C, L, P))
        self._X = np.empty((L, P))
        self._S = np.zeros(P)
        self._S_shaped = self._S.reshape(self._shape)

    def lagged(self) -> np.ndarray:
        """The lagged sum, shape ``shape`` (an internal buffer: valid until the next call)."""
        ck = self.c_kernel()
        if ck is not None:
            ck[0].soe_lagged(ck[1], self._P, self._ctx[3])
            return self._S_shaped
        M, C = self._M, self._C
        work = self._work
        if work.shape[0] == 0:
            self._S[...] = 0.0
            return self._S_shaped
        if M:
            win = self._buf[self._pos : self._pos + M]  # (M, C, P), lag order
            if C == 1:
                np.multiply(self._Wn[:, 0], win[:, 0], out=work[:M])
            else:
                tmp = self._tmpM
                np.multiply(self._Wn, win, out=tmp)
                np.add(tmp[:, 0], tmp[:, 1], out=work[:M])  # T = ((W0 r0) + W1 r1) + ...
                for c in range(2, C):
                    work[:M] += tmp[:, c]
        sequential_rows(work, self._S)
        return self._S_shaped

    def record_slot(self) -> np.ndarray:
        """``(C, P)`` view where the next record goes (write it, then :meth:`commit_slot`)."""
        if self._M == 0:
            return self._buf[0]  # the scratch slot: the record goes straight into the modes
        if self._pos == 0:
            self._move_up()
        return self._buf[self._pos - 1]

    def record_slots(self, count: int) -> np.ndarray:
        """``(count, C, P)`` views of the next ``count`` record slots in commit order (n_near > 1).

        The slots stay put until all ``count`` are committed (one :meth:`commit_slot` each, in
        order); records that are known in advance can be written for all of them at once.
        """
        if self._M == 0:
            raise ConfigError("record_slots needs a near field (n_near > 1)")
        if count > self._R:  # grow the free space below the window
            M, pos = self._M, self._pos
            buf = np.zeros((count + M,) + self._buf.shape[1:])
            buf[count : count + M] = self._buf[pos : pos + M]
            self._buf, self._R, self._pos = buf, count, count
            self._ctx = None
        elif self._pos < count:
            self._move_up()
        pos = self._pos
        return self._buf[pos - count : pos][::-1]

    def lagged_flat(self) -> np.ndarray:
        """The (P,) buffer that :meth:`lagged` fills (the same array for the operator's life)."""
        return self._S

    def _move_up(self) -> None:
        M, R, pos = self._M, self._R, self._pos
        self._buf[R : R + M] = self._buf[pos : pos + M].copy()
        self._pos = R

    def commit_slot(self) -> None:
        ck = self.c_kernel()
        if ck is not None:
            ck[0].soe_commit(ck[1])
            return
        M, C = self._M, self._C
        if self.n_exponentials:
            old = self._buf[self._pos + M - 1] if M else self._buf[0]  # (C, P): lag M leaves the near field
            X = self._X
            if C == 1:
                np.multiply(self._F[0], old[0], out=X)
            else:
                np.multiply(self._F, old[:, None, :], out=self._tmpCL)
                np.add(self._tmpCL[0], self._tmpCL[1], out=X)
                for c in range(2, C):
                    X += self._tmpCL[c]
            H = self._work[M:]
            H *= self._Ef
            H += X
        if M:
            self._pos -= 1
        self._n += 1

    def forget(self, columns: np.ndarray) -> None:
        self._buf[:, :, columns] = 0.0
        self._work[:, columns] = 0.0

    def get_state(self) -> dict:
        M = self._M
        win = self._buf[self._pos : self._pos + M]  # (M, C, P)
        buf = np.moveaxis(win, 0, -1).reshape((self._C,) + self._shape + (M,))
        modes = np.moveaxis(self._work[M:], 0, -1).reshape(self._shape + (self.n_exponentials,))
        return {"n": self._n, "buf": buf.copy(), "modes": modes.copy()}

    def set_state(self, state: dict) -> None:
        n = _state_n(state)
        M, L, P = self._M, self.n_exponentials, self._P
        buf = _state_array(state, "buf", (self._C,) + self._shape + (M,))
        H = _state_array(state, "modes", self._shape + (L,))
        self._pos = self._R
        self._buf[self._R : self._R + M] = np.moveaxis(buf.reshape(self._C, P, M), -1, 0)
        self._work[M:] = H.reshape(P, L).T
        self._n = n


def short_history(near: np.ndarray, shape: tuple) -> SOEHistory:
    """Short memory: the near field only (lags ``>= near.shape[1]`` dropped). Biased."""
    C = np.asarray(near).shape[0]
    return SOEHistory(near, np.zeros(0), np.zeros((C, 0)), shape)
