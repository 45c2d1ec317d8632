"""The containment law's step in the C kernel (private): ``fk_law_step`` of
``fractional/csrc/fomuav_frac.c``, one foreign call a step instead of ~50 numpy calls.

:class:`CLawStep` drives the law's own fractional operators (their SOE histories, through the
addresses the C kernel already uses for them) and leaves them exactly as their numpy path would:
the same records committed, the same ``value``, ``_last`` and step counts, so that ``get_state``,
``set_state`` and a later numpy step continue bit for bit. It serves a law whose three operators
run on the C kernel with SOE memory (orders strictly between 0 and 1); otherwise, and for any
step with a non-finite input or output (nothing is committed then), the law takes its numpy path.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..fractional._ckernel import FkLaw
from ..fractional.memory import SOEHistory

__all__ = ["CLawStep"]


def _soe_address(integral) -> tuple[object, int] | None:
    """(kernel, FkSoe address) of an RLIntegral on the C kernel with SOE memory, else None."""
    hist = integral._hist
    return hist.c_kernel() if isinstance(hist, SOEHistory) else None


class CLawStep:
    """The C path of one :class:`~fomuav_link.control.law.AdaptiveSlidingMode` (see the module
    doc); :meth:`make` returns None where the law cannot take it."""

    def __init__(self, law, kernel, addresses: dict[str, int]):
        self.law, self.k = law, kernel
        n = law.n
        spec, var = law.spec, law.variant
        C = law.basis.size if law.nn_on else 0
        self.C = C
        self.u, self.s, self.nn, self.ie = (np.zeros((n, 3)) for _ in range(4))
        self.rate_w, self.w_next = np.zeros((n, 3, max(C, 1))), np.zeros((n, 3, max(C, 1)))
        self.rate_m, self.m_next = np.zeros(n), np.zeros(n)
        self.last_e = np.zeros((n, 3))
        self.w = np.zeros((n, 3, max(C, 1)))
        self.m = np.zeros(n)
        self.scratch = np.zeros(6 + C)
        self.centres = np.ascontiguousarray(law.basis.centres if C else np.zeros((1, 6)))
        surf = law.surface._integral
        mass = law.mass
        wts = law.weights
        self.w0 = np.ascontiguousarray(wts.y0 if C else np.zeros((n, 3, 1)))
        self.m0 = np.ascontiguousarray(mass.y0 if mass is not None else np.zeros(n))
        projected = mass is not None and mass.lower is not None
        self.law_struct = FkLaw(
            n, C, int(law.surface.with_velocity), int(spec.switching == "boundary"), int(mass is not None),
            int(projected), law.surface.lambda1, law.surface.lambda2, law.surface.rho, spec.k1, spec.k2,
            spec.phi, law.g, law.basis.span if C else 1.0, law.basis._inv_w2 if C else 0.0,
            var.nn_sign * spec.gamma_w, var.mass_sign * spec.gamma_m * law.g,
            mass.lower if projected else 0.0, mass.upper if projected else 0.0,
            addresses["surf"], surf._w0a, surf._w0b, self.last_e.ctypes.data,
            addresses.get("wts", 0), wts._integral._w0a if C else 0.0, wts._integral._w0b if C else 0.0,
            self.w0.ctypes.data, self.w.ctypes.data, self.centres.ctypes.data,
            addresses.get("mass", 0), mass._integral._w0a if mass is not None else 0.0,
            mass._integral._w0b if mass is not None else 0.0, self.m0.ctypes.data, self.m.ctypes.data,
            self.scratch.ctypes.data,
        )  # fmt: skip
        self.ptr = ctypes.addressof(self.law_struct)
        self.args = [
            a.ctypes.data
            for a in (self.u, self.s, self.nn, self.ie, self.rate_w, self.w_next, self.rate_m, self.m_next)
        ]

    @classmethod
    def make(cls, law) -> CLawStep | None:
        """The C path of ``law``, or None (an operator off the C kernel or off SOE memory)."""
        surf = _soe_address(law.surface._integral)
        if surf is None:
            return None
        addresses = {"surf": surf[1]}
        for name, op in (("wts", law.weights), ("mass", law.mass)):
            if op is None or (name == "wts" and not law.nn_on):
                continue
            ck = _soe_address(op._integral)
            if ck is None:
                return None
            addresses[name] = ck[1]
        return cls(law, surf[0], addresses)

    def step(self, e: np.ndarray, ev: np.ndarray, m_hat: np.ndarray):
        """``(u, s, nn)`` (n, 3) of this step with the operators advanced, or None when the numpy
        path must take the step (nothing changed then). ``e``, ``ev`` (n, 3); ``m_hat`` (n,)."""
        law = self.law
        surf = law.surface._integral
        if surf._last is None:  # the first sample: nothing to integrate yet (numpy path)
            return None
        # the histories' C views, as they are now (reset() or set_state() may rebuild them)
        L = self.law_struct
        for field, op in (("surf", surf), ("wts", law.weights if self.C else None), ("mass", law.mass)):
            if op is not None:
                ck = _soe_address(op if field == "surf" else op._integral)
                if ck is None:
                    return None
                setattr(L, field, ck[1])
        np.copyto(self.last_e, surf._last)
        np.copyto(self.m, m_hat)
        if self.C:
            np.copyto(self.w, law.weights.value)
        e = np.ascontiguousarray(e, dtype=np.float64)
        ev = np.ascontiguousarray(ev, dtype=np.float64)
        if e.shape != self.u.shape or ev.shape != self.u.shape:
            return None  # the numpy path names the bad shape
        if self.k.law_step(self.ptr, e.ctypes.data, ev.ctypes.data, *self.args):
            return None
        surf._n += 1
        surf._last = e.copy()
        if self.C:
            w = law.weights
            w._integral._n += 1
            w._integral._last = self.rate_w.copy()
            w.value = self.w_next.copy()
        if law.mass is not None:
            m = law.mass
            m._integral._n += 1
            m._integral._last = self.rate_m.copy()
            m.value = self.m_next.copy()
        return self.u.copy(), self.s.copy(), self.nn.copy()
