"""The containment law's step in the C kernel (private): ``fk_law_step`` of
``fractional/csrc/fomuav_frac.c``, one foreign call a step instead of ~50 numpy calls.

:class:`CLawStep` drives the law's own fractional operators (their SOE histories, through
``RLIntegral.kernel_view``) and leaves them exactly as their numpy path would (the same records
committed, then ``stepped_elsewhere``: the same values, last samples and step counts), so that
``get_state``, ``set_state`` and a later numpy step continue bit for bit. It serves a law whose three operators
run on the C kernel with SOE memory (orders strictly between 0 and 1); otherwise, and for any
step with a non-finite input or output (nothing is committed then), the law takes its numpy path.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..fractional._ckernel import FkLaw, kernel

__all__ = ["CLawStep"]


class CLawStep:
    """The C path of one :class:`~fomuav_link.control.law.AdaptiveSlidingMode` (see the module
    doc); :meth:`make` returns None where the law cannot take it."""

    def __init__(self, law, views: dict[str, tuple[int, float, float]]):
        self.law, self.kernel = law, kernel()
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
        mass = law.mass
        wts = law.weights
        self.w0 = np.ascontiguousarray(wts.y0 if C else np.zeros((n, 3, 1)))
        self.m0 = np.ascontiguousarray(mass.y0 if mass is not None else np.zeros(n))
        projected = mass is not None and mass.lower is not None
        self.law_struct = FkLaw(
            n, C, int(law.surface.with_velocity), int(spec.switching == "boundary"), int(mass is not None),
            int(projected), law.surface.lambda1, law.surface.lambda2, law.surface.rho, spec.k1, spec.k2,
            spec.phi, law.g, law.basis.span if C else 1.0, law.basis.inv_width2 if C else 0.0,
            var.nn_sign * spec.gamma_w, var.mass_sign * spec.gamma_m * law.g,
            mass.lower if projected else 0.0, mass.upper if projected else 0.0,
            *views["surf"], self.last_e.ctypes.data,
            *views.get("wts", (0, 0.0, 0.0)), self.w0.ctypes.data, self.w.ctypes.data, self.centres.ctypes.data,
            *views.get("mass", (0, 0.0, 0.0)), self.m0.ctypes.data, self.m.ctypes.data,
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
        views = cls._views(law)
        return None if views is None else cls(law, views)

    @staticmethod
    def _integrals(law) -> dict:
        out = {"surf": law.surface.integral}
        if law.nn_on:
            out["wts"] = law.weights.integral
        if law.mass is not None:
            out["mass"] = law.mass.integral
        return out

    @classmethod
    def _views(cls, law) -> dict[str, tuple[int, float, float]] | None:
        views = {}
        for name, integral in cls._integrals(law).items():
            view = integral.kernel_view()
            if view is None:
                return None
            views[name] = view
        return views

    def step(self, e: np.ndarray, ev: np.ndarray, m_hat: np.ndarray):
        """``(u, s, nn)`` (n, 3) of this step with the operators advanced, or None when the numpy
        path must take the step (nothing changed then). ``e``, ``ev`` (n, 3); ``m_hat`` (n,)."""
        law = self.law
        surf = law.surface.integral
        if surf.last is None:  # the first sample: nothing to integrate yet (numpy path)
            return None
        views = self._views(law)  # as they are now: reset() or set_state() may rebuild them
        if views is None:
            return None
        for name, (address, _w0a, _w0b) in views.items():
            setattr(self.law_struct, name, address)
        np.copyto(self.last_e, surf.last)
        np.copyto(self.m, m_hat)
        if self.C:
            np.copyto(self.w, law.weights.value)
        e = np.ascontiguousarray(e, dtype=np.float64)
        ev = np.ascontiguousarray(ev, dtype=np.float64)
        if e.shape != self.u.shape or ev.shape != self.u.shape:
            return None  # the numpy path names the bad shape
        if self.kernel.law_step(self.ptr, e.ctypes.data, ev.ctypes.data, *self.args):
            return None
        surf.stepped_elsewhere(e)
        if self.C:
            law.weights.stepped_elsewhere(self.rate_w, self.w_next)
        if law.mass is not None:
            law.mass.stepped_elsewhere(self.rate_m, self.m_next)
        return self.u.copy(), self.s.copy(), self.nn.copy()
