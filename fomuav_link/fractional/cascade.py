"""RLCascade: the two RL integrals of a fractional double integrator, fused into one operator.

The Volterra form of ``D^b y = f, D^b z = y`` (Caputo, ``y(0) = y0``, ``z(0) = z0``) is::

    y = y0 + I^b[f]          z = z0 + I^b[y]

(the plant's ``v = v0 + I^a[acc]``, ``x = x0 + I^a[v]``). Step ``j`` covers ``[t_j, t_{j+1}]``
with ``f`` linear from its start value to its end value and ``y`` linear from ``y_j`` to
``y_{j+1}``; it computes exactly -- same operations, same order, same bits -- what two
:class:`~fomuav_link.fractional.RLIntegral` objects ``Iy``, ``Iz`` of the same order, step and
memory compute::

    y_{j+1} = y0 + Iy.step(f_start, f_end)
    z_{j+1} = z0 + Iz.step(y_j, y_{j+1})

i.e. (operators.py's update, ``Wa0 = dt**b A_0``, ``Wb0 = dt**b B_0``)::

    y_{j+1} = y0 + ((Wa0*f_start + Wb0*f_end) + S_y)
    z_{j+1} = z0 + ((Wa0*y_j + Wb0*y_{j+1}) + S_z)

then both commit their records ``(f_start, f_end)`` and ``(y_j, y_{j+1})``. The two integrals
have the same weights and SOE table, so they share ONE history of stacked samples
``(2, *shape)``: the lagged sums ``S_y, S_z`` of both come from one call before the new samples
are known, the records of both are committed together. :meth:`advance` takes all the ``f``
samples of several steps at once (the plant's held command makes them known in advance), so
the ``f``-dependent terms and records are computed for all steps in a few calls.

Order 1 is the plain trapezoid running sum of RLIntegral (``S`` is the previous value).
:meth:`integral_states` / :meth:`set_integral_states` read and write the state in the format
of the two RLIntegral objects (``RLIntegral.get_state()``), so either implementation can
continue the other's run bit-identically.

Inputs are not checked for NaN/Inf here (the plant checks its command once per control step
and its state after it); shapes are.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ._checks import check_dt, check_order, check_sample
from .memory import FullHistory, History, SOEHistory, resolve_memory, sequential_rows
from .operators import make_rl_history

__all__ = ["RLCascade"]


class RLCascade:
    """``y = y0 + I^b[f]``, ``z = z0 + I^b[y]`` (module docstring), one step = one RL step each.

    Args:
        order: b in (0, 1].
        dt: step (s), finite > 0.
        y0, z0: initial values, same shape (fixes the sample shape).
        memory: ``"soe"`` (default), ``"full"`` or ``ShortMemory(window_s)``.
        tol, horizon: SOE table parameters (as RLIntegral).
    """

    def __init__(
        self,
        order: float,
        dt: float,
        y0: object,
        z0: object,
        memory: object = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        self.order = check_order(order, "order", upper_inclusive=True)
        self.dt = check_dt(dt)
        self.y0 = check_sample(y0, np.shape(y0), "y0")
        self.shape = self.y0.shape
        self.z0 = check_sample(z0, self.shape, "z0")
        self.memory = resolve_memory(memory)
        self._P1 = int(self.y0.size)
        self._hist: History | None = None
        if self.order == 1.0:
            self._w0a = self._w0b = 0.5 * self.dt
        else:
            self._hist, w0 = make_rl_history("trapezoid", self.order, self.dt, (2, self._P1), self.memory, tol, horizon)
            self._w0a, self._w0b = float(w0[0]), float(w0[1])
        self._fast = isinstance(self._hist, SOEHistory) and self._hist.n_near > 1
        self._y0f = self.y0.reshape(-1).copy()
        self._z0f = self.z0.reshape(-1).copy()
        self.reset()

    @property
    def n(self) -> int:
        """Steps taken."""
        return self._n

    @property
    def n_exponentials(self) -> int:
        """Exponential modes of the shared history (0 for full and short memory)."""
        return 0 if self._hist is None else self._hist.n_exponentials

    @property
    def y(self) -> np.ndarray:
        """Current ``y`` (a copy), shape ``shape``."""
        return self._y.reshape(self.shape).copy()

    @property
    def z(self) -> np.ndarray:
        """Current ``z`` (a copy), shape ``shape``."""
        return self._z.reshape(self.shape).copy()

    def reset(self) -> None:
        """Back to ``t = 0``: ``y = y0``, ``z = z0``, no history."""
        P1 = self._P1
        self._n = 0
        self._y0f[...] = self.y0.reshape(-1)  # restart() may have moved them
        self._z0f[...] = self.z0.reshape(-1)
        self._y = self._y0f.copy()
        self._z = self._z0f.copy()
        self._f_last: np.ndarray | None = None  # the last f_end (RLIntegral's "last" of Iy)
        self._sums = np.zeros((2, P1))  # order 1: the running sums of Iy, Iz
        self._t1 = np.empty(P1)
        self._t2 = np.empty(P1)
        self._scratch = np.empty(2 * P1)
        if self._hist is not None:
            self._hist.reset()

    def advance(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take ``S = len(f) - 1`` steps; step i has ``f`` linear from ``f[i]`` to ``f[i+1]``.

        Args:
            f: ``(S + 1, *shape)`` float samples, S >= 1 (not checked for NaN/Inf).

        Returns:
            ``(y, z)`` after the S steps, each ``shape`` (new arrays).
        """
        f = np.asarray(f, dtype=float)
        if f.ndim != len(self.shape) + 1 or f.shape[1:] != self.shape or f.shape[0] < 2:
            raise ConfigError(f"f must have shape (S + 1, *{self.shape}) with S >= 1, got {f.shape}")
        S = f.shape[0] - 1
        ff = f.reshape(S + 1, self._P1)
        ck = self._hist.c_kernel() if self._fast else None
        if ck is not None:  # _advance_soe in C (csrc/fomuav_frac.c: fk_cascade_soe), one call
            ff = np.ascontiguousarray(ff)
            ck[0].cascade_soe(
                ck[1], S, self._w0a, self._w0b, ff.ctypes.data, self._y0f.ctypes.data, self._z0f.ctypes.data,
                self._y.ctypes.data, self._z.ctypes.data, self._scratch.ctypes.data,
            )  # fmt: skip
            self._f_last = ff[-1].copy()
            self._n += S
            return self._y.reshape(self.shape).copy(), self._z.reshape(self.shape).copy()
        T0 = self._w0a * ff[:-1]  # the lag-0 term of Iy for every step: Wa0*f_start + Wb0*f_end
        T0 += self._w0b * ff[1:]
        if self._hist is None:
            self._advance_order1(T0)
        elif self._fast:
            self._advance_soe(ff, T0)
        else:
            self._advance_generic(ff, T0)
        self._f_last = ff[-1].copy()
        self._n += S
        return self._y.reshape(self.shape).copy(), self._z.reshape(self.shape).copy()

    def _advance_soe(self, ff: np.ndarray, T0: np.ndarray) -> None:
        """memory.py's SOE equations on the stacked history, inlined, with two savings that change
        no value: the records of ``Iy`` (the ``f`` samples) are written for all steps at once,
        and the lagged sum of ``Iz`` is formed only at the last step (``z`` is not needed in
        between, and a column's ``S`` does not depend on the other columns)."""
        S, P1 = T0.shape
        h = self._hist  # an SOEHistory with n_near > 1; its arrays are used directly (same package)
        M, L = h._M, h.n_exponentials
        slots = h.record_slots(S)  # (S, C, 2 * P1) in commit order; nothing moves until committed
        slots[:, 0, :P1] = ff[:-1]  # records of Iy: (f_start, f_end)
        slots[:, 1, :P1] = ff[1:]
        buf, pos0 = h._buf, h._pos
        work, Wn, tmpM, Sv = h._work, h._Wn, h._tmpM, h._S
        H, F, Ef, X, tmpCL = work[M:], h._F, h._Ef, h._X, h._tmpCL
        y0, t1 = self._y0f, self._t1
        add, mul = np.add, np.multiply
        # views of the y columns (Iy's half), all that the intermediate steps need
        buf_y, tmp_y, tmp0_y, tmp1_y = buf[:, :, :P1], tmpM[:, :, :P1], tmpM[:, 0, :P1], tmpM[:, 1, :P1]
        workM_y, work_y, Sy = work[:M, :P1], work[:, :P1], Sv[:P1]
        red = np.add.reduce if P1 >= 2 else None  # sequential_rows, inlined (P >= 2: rows in order)
        y = self._y
        for i in range(S):
            pos = pos0 - i  # the near window is buf[pos : pos + M], lag 1 first
            slot = slots[i]
            y_new = slot[1, P1:]  # y_{j+1} is computed straight into its record slot
            slot[0, P1:] = y  # the record of Iz: (y_j, y_{j+1})
            if i < S - 1:  # lagged: S_y only
                mul(Wn, buf_y[pos : pos + M], out=tmp_y)
                add(tmp0_y, tmp1_y, out=workM_y)
                red(work_y, axis=0, out=Sy) if red else sequential_rows(work_y, Sy)
                add(T0[i], Sy, out=t1)
                add(y0, t1, out=y_new)
            else:  # the last step: S_y and S_z, y and z
                mul(Wn, buf[pos : pos + M], out=tmpM)
                add(tmpM[:, 0], tmpM[:, 1], out=work[:M])
                red(work, axis=0, out=Sv) if red else sequential_rows(work, Sv)
                add(T0[i], Sy, out=t1)
                add(y0, t1, out=y_new)
                self._z_update(y, y_new, Sv[P1:])
            if L:  # commit: the record at lag M enters the modes, H = E*H + (Fa*oa + Fb*ob)
                mul(F, buf[pos + M - 1][:, None, :], out=tmpCL)
                add(tmpCL[0], tmpCL[1], out=X)
                H *= Ef  # E*H, E repeated over the columns
                H += X
            y = y_new
        h._pos = pos0 - S
        h._n += S
        self._y[...] = y

    def _z_update(self, y: np.ndarray, y_new: np.ndarray, Sz: np.ndarray) -> None:
        t1, t2 = self._t1, self._t2
        np.multiply(self._w0a, y, out=t1)
        np.multiply(self._w0b, y_new, out=t2)
        np.add(t1, t2, out=t1)
        np.add(t1, Sz, out=t1)
        np.add(self._z0f, t1, out=self._z)  # z0 + ((Wa0*y_j + Wb0*y_{j+1}) + S_z)

    def _advance_generic(self, ff: np.ndarray, T0: np.ndarray) -> None:
        """Any backend through lagged()/record_slot()/commit_slot() (full memory; short memory of
        one step); full memory forms Iz's lagged sum only at the last step."""
        S, P1 = T0.shape
        hist = self._hist
        y, z = self._y, self._z
        partial = isinstance(hist, FullHistory)  # Iz's sum only at the last step (O(n) each)
        for i in range(S):
            last = i == S - 1
            lag = np.reshape(hist.lagged(P1) if partial and not last else hist.lagged(), (2, P1))
            y_new = self._y0f + (T0[i] + lag[0])
            if last:
                np.copyto(z, self._z0f + ((self._w0a * y + self._w0b * y_new) + lag[1]))
            slot = hist.record_slot()
            slot[0, :P1] = ff[i]
            slot[0, P1:] = y
            slot[1, :P1] = ff[i + 1]
            slot[1, P1:] = y_new
            hist.commit_slot()
            np.copyto(y, y_new)

    def _advance_order1(self, T0: np.ndarray) -> None:
        sy, sz = self._sums
        y, z = self._y, self._z
        for i in range(T0.shape[0]):
            sy[...] = sy + T0[i]  # RLIntegral: sum + (half*a + half*b)
            y_new = self._y0f + sy
            sz[...] = sz + (self._w0a * y + self._w0b * y_new)
            np.copyto(z, self._z0f + sz)
            np.copyto(y, y_new)

    def restart(self, entries: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
        """Restart the flattened sample ``entries`` (int array) at the current time from ``y``,
        ``z`` (same length): their history is forgotten and their initial values become ``y``,
        ``z``, i.e. from now on ``y = y + I^b[f]`` and ``z = z + I^b[y]`` with the integrals
        taken from now (Caputo from a new initial time). Other entries are untouched."""
        entries = np.asarray(entries, dtype=np.intp)
        y = np.asarray(y, dtype=float).reshape(-1)
        z = np.asarray(z, dtype=float).reshape(-1)
        if entries.shape != y.shape or entries.shape != z.shape:
            raise ConfigError(
                f"restart: entries, y and z must have the same length, got {entries.shape}, {y.shape}, {z.shape}"
            )
        self._y0f[entries] = y
        self._z0f[entries] = z
        self._y[entries] = y
        self._z[entries] = z
        if self._f_last is not None:
            self._f_last[entries] = 0.0
        self._sums[:, entries] = 0.0
        if self._hist is not None:
            self._hist.forget(np.concatenate((entries, entries + self._P1)))

    @property
    def initial_values(self) -> tuple[np.ndarray, np.ndarray]:
        """The current initial values ``(y0, z0)`` (moved by :meth:`restart`), copies, ``shape``."""
        return self._y0f.reshape(self.shape).copy(), self._z0f.reshape(self.shape).copy()

    def set_initial_values(self, y0: np.ndarray, z0: np.ndarray) -> None:
        """Set the initial values (as :attr:`initial_values` returned them; state restore)."""
        self._y0f[...] = np.asarray(y0, dtype=float).reshape(-1)
        self._z0f[...] = np.asarray(z0, dtype=float).reshape(-1)

    # ------------------------------------------------------------------ states

    def integral_states(self) -> tuple[dict, dict]:
        """The states of ``Iy`` and ``Iz`` in ``RLIntegral.get_state()`` format (copies)."""
        sh = self.shape
        hists: list = [None, None]
        if self._hist is not None:
            h = self._hist.get_state()
            hists = [{"n": h["n"]}, {"n": h["n"]}]
            for key, value in h.items():
                if key in ("buf", "records"):  # (C, 2, P1, m)
                    for q in range(2):
                        hists[q][key] = value[:, q].reshape((value.shape[0],) + sh + (value.shape[-1],)).copy()
                elif key == "modes":  # (2, P1, L)
                    for q in range(2):
                        hists[q][key] = value[q].reshape(sh + (value.shape[-1],)).copy()
        started = self._n > 0
        last_y = self._f_last.reshape(sh).copy() if started else None
        last_z = self._y.reshape(sh).copy() if started else None
        return (
            {"n": self._n, "last": last_y, "sum": self._sums[0].reshape(sh).copy(), "history": hists[0]},
            {"n": self._n, "last": last_z, "sum": self._sums[1].reshape(sh).copy(), "history": hists[1]},
        )

    def set_integral_states(self, first: dict, second: dict, y: object, z: object) -> None:
        """Restore from the states of ``Iy`` and ``Iz`` (``RLIntegral.get_state()`` format) and
        the current ``y``, ``z``; a bit-identical continuation. ConfigError if they do not fit."""
        sh, P1 = self.shape, self._P1
        try:
            n = [int(s["n"]) for s in (first, second)]
            hs = [s["history"] for s in (first, second)]
            sums = [check_sample(s["sum"], sh, "state['sum']") for s in (first, second)]
        except (KeyError, TypeError):
            raise ConfigError("state: need two RLIntegral.get_state() dicts (keys n, last, sum, history)") from None
        if n[0] != n[1]:
            raise ConfigError(f"state: the two integrals took different numbers of steps ({n[0]}, {n[1]})")
        y = check_sample(y, sh, "y").reshape(-1)
        z = check_sample(z, sh, "z").reshape(-1)
        f_last = first.get("last")
        f_last = None if f_last is None else check_sample(f_last, sh, "state['last']").reshape(-1)
        if self._hist is not None:
            if not all(isinstance(h, dict) for h in hs):
                raise ConfigError("state['history'] is None but this operator has memory")
            merged: dict = {"n": n[0]}
            try:
                for key in hs[0]:
                    if key in ("buf", "records"):
                        parts = [np.asarray(h[key], dtype=float) for h in hs]
                        merged[key] = np.stack([p.reshape(p.shape[0], P1, p.shape[-1]) for p in parts], axis=1)
                    elif key == "modes":
                        parts = [np.asarray(h[key], dtype=float) for h in hs]
                        merged[key] = np.stack([p.reshape(P1, p.shape[-1]) for p in parts], axis=0)
            except (KeyError, ValueError, IndexError) as exc:
                raise ConfigError(f"state['history'] does not fit this operator: {exc}") from None
            self._hist.set_state(merged)
        self._n = n[0]
        self._sums = np.stack([s.reshape(-1) for s in sums])
        self._f_last = f_last
        self._y, self._z = y.copy(), z.copy()
