"""Fractional-order adaptive laws ``D^a y = r`` with optional projection onto a box.

The rate ``r_k`` computed at control step ``k`` is held over ``[t_k, t_k+1)``
(zero-order hold, as a sampled controller applies it), so the Caputo law
``D^a y = r`` has the exact solution

    y(t_{k+1}) = y(0) + I^a[r](t_{k+1})

for the piecewise-constant ``r``. ``I^a`` is ``fractional.RLIntegral`` with
the same value at both ends of each step (the product-integration rectangle,
exact for a held input). This integrates the adaptive laws of the
controllers (mass estimate, NN weights).

Projection onto ``[lower, upper]`` (Assumption 4.3 for the mass): the rate is
set to zero where the estimate sits at a bound and the rate pushes outward,
and the estimate is clipped to the box (the fractional memory of earlier
rates can otherwise carry it one step past a bound).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..fractional import RLIntegral

__all__ = ["FractionalAdaptiveLaw"]


class FractionalAdaptiveLaw:
    """``D^a y = r`` for an array ``y`` of any shape, elementwise.

    Args:
        alpha: fractional order a in (0, 1] (a = 1: the integer-order integral).
        dt: control step, s.
        y0: initial value, array (its shape is the law's shape).
        lower, upper: projection box (scalars), or None for none.
        memory, tol, horizon: memory of the integrator (``fractional.RLIntegral``).
    """

    def __init__(
        self,
        alpha: float,
        dt: float,
        y0: np.ndarray,
        *,
        lower: float | None = None,
        upper: float | None = None,
        memory: str = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        if (lower is None) != (upper is None):
            raise ConfigError("lower/upper: give both bounds of the projection or neither")
        if lower is not None and not lower < upper:
            raise ConfigError(f"lower: must be < upper, got {lower} and {upper}")
        self.y0 = np.array(y0, dtype=np.float64)
        self.lower, self.upper = lower, upper
        self._integral = RLIntegral(alpha, dt, self.y0.shape, memory=memory, tol=tol, horizon=horizon)
        self.value = self.y0.copy()

    def reset(self) -> None:
        """Back to ``y0`` with no memory."""
        self._integral.reset()
        self.value = self.y0.copy()

    def step(self, rate: np.ndarray) -> np.ndarray:
        """Hold ``rate`` (shape of y) over one step; returns (and stores) y at the next step."""
        if self.lower is not None:
            y = self.value
            outward = ((y >= self.upper) & (rate > 0.0)) | ((y <= self.lower) & (rate < 0.0))
            rate = np.where(outward, 0.0, rate)
        y_next = self.y0 + self._integral.step(rate, rate)
        if self.lower is not None:
            y_next = np.clip(y_next, self.lower, self.upper)
        self.value = y_next
        return y_next

    @property
    def integral(self) -> RLIntegral:
        """The ``I^a`` integrator of the held rates (for the law's C step, control/_claw.py)."""
        return self._integral

    def stepped_elsewhere(self, rate: np.ndarray, y_next: np.ndarray) -> None:
        """A kernel function took this law's step (``fk_law_step``: the projected ``rate`` held
        over the step, ``y_next`` the clipped value it reached): keep both, as :meth:`step` would."""
        self._integral.stepped_elsewhere(rate)
        self.value = np.array(y_next, dtype=np.float64)

    def get_state(self) -> dict:
        return {"integral": self._integral.get_state(), "value": self.value.copy()}

    def set_state(self, state: dict) -> None:
        self._integral.set_state(state["integral"])
        self.value = np.array(state["value"], dtype=np.float64)
