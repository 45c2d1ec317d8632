"""Sliding surfaces and switching functions of the containment controllers.

    sig(e)^rho = sign(e) |e|^rho                          per axis
    s = ev + I^(1-a) e + l1 e + l2 sig(e)^rho             corrected (ftag, baseline; SPEC 3.2)
    s =      I^(1-a) e + l1 e + l2 sig(e)^rho             as printed (3.1) (published)

``I^(1-a)`` is the Riemann-Liouville integral of order ``1 - a`` (the
article's ``D^(a-1)``), computed online from the sampled errors by the
product-integration trapezoid of ``fractional.RLIntegral`` (linear between
samples, zero before t = 0). Everything is elementwise across vehicles.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..fractional import RLIntegral
from ..fractional.kernels import pow_libm
from ..kinds import SWITCHING_KINDS

__all__ = ["sig", "switch", "SWITCHING_KINDS", "SlidingSurface"]


def sig(e: np.ndarray, rho: float) -> np.ndarray:
    """``sign(e) |e|^rho`` elementwise (0 at 0); the power is libm's, as the law's C kernel's."""
    return np.sign(e) * pow_libm(np.abs(e), rho)


def switch(s: np.ndarray, kind: str, phi: float) -> np.ndarray:
    """Switching term: ``sign(s)`` or, for ``boundary``, ``sat(s / phi)`` clipped to [-1, 1]."""
    if kind == "sign":
        return np.sign(s)
    if kind == "boundary":
        return np.clip(s / phi, -1.0, 1.0)
    raise ConfigError(f"switching: must be one of {SWITCHING_KINDS}, got {kind!r}")


class SlidingSurface:
    """The sliding variable of ``n`` followers, with its own fractional memory of ``e``.

    Args:
        alpha: fractional order a in (0, 1] (a = 1: ``I^0 e = e``).
        dt: control step, s.
        n: number of followers.
        lambda1, lambda2, rho: surface gains (l1, l2 > 0, 0 < rho < 1).
        with_velocity: add ``ev`` (corrected surface) or not (as printed).
        memory, tol, horizon: memory of the ``I^(1-a)`` integrator (``fractional.RLIntegral``).
    """

    def __init__(
        self,
        alpha: float,
        dt: float,
        n: int,
        lambda1: float,
        lambda2: float,
        rho: float,
        *,
        with_velocity: bool,
        memory: str = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        self.lambda1, self.lambda2, self.rho = float(lambda1), float(lambda2), float(rho)
        self.with_velocity = bool(with_velocity)
        self._integral = RLIntegral(1.0 - alpha, dt, (n, 3), memory=memory, tol=tol, horizon=horizon)

    def reset(self) -> None:
        """Forget the error history (before step 0)."""
        self._integral.reset()

    @property
    def integral(self) -> RLIntegral:
        """The ``I^(1-a)`` integrator of ``e`` (for the law's C step, control/_claw.py)."""
        return self._integral

    def step(self, e: np.ndarray, ev: np.ndarray) -> np.ndarray:
        """s (n, 3) at this step, from e (n, 3) m and ev (n, 3) m/s^a; call once per step, in order."""
        ie = self._integral.push(e)
        s = ie + self.lambda1 * e + self.lambda2 * sig(e, self.rho)
        if self.with_velocity:
            s = ev + s
        return s

    def get_state(self) -> dict:
        return {"integral": self._integral.get_state()}

    def set_state(self, state: dict) -> None:
        self._integral.set_state(state["integral"])
