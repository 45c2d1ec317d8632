"""The actuator of each vehicle: loss of effectiveness, additive bias and per-axis saturation.

    u = clip(G u_c + f(t), lower, upper)        G = diag(effectiveness), per axis, N, NEU

computed elementwise as ``effectiveness * u_c + f`` then clipped (``min(max(., lower), upper)``).
An axis is *saturated* when ``G u_c + f`` lies strictly outside ``[lower, upper]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .signals import SinusoidSignal

__all__ = ["Actuator", "ActuatorOutput"]


@dataclass(frozen=True)
class ActuatorOutput:
    """What the actuator applies: ``u`` (n, 3) N NEU and which axes clipped, ``saturated`` (n, 3) bool."""

    u: np.ndarray
    saturated: np.ndarray


def _rows3(a, n: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(a, dtype=np.float64), (n, 3)).copy()
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: must be finite, got {arr}")
    return arr


class Actuator:
    """Faulty, saturating actuators of ``n`` vehicles.

    Args:
        effectiveness: diagonal of ``G``, ``(n, 3)`` or ``(3,)``, each in (0, 1].
        bias: the additive fault ``f(t)`` (N) of each vehicle.
        lower, upper: per-axis force bounds, N, ``(n, 3)`` or ``(3,)``, ``lower < upper``.
    """

    def __init__(self, effectiveness, bias: SinusoidSignal, lower, upper):
        n = bias.n
        self.effectiveness = _rows3(effectiveness, n, "effectiveness")
        self.lower = _rows3(lower, n, "lower")
        self.upper = _rows3(upper, n, "upper")
        if np.any(self.effectiveness <= 0) or np.any(self.effectiveness > 1):
            raise ConfigError(f"effectiveness: entries must lie in (0, 1], got {self.effectiveness}")
        if np.any(self.lower >= self.upper):
            raise ConfigError(f"lower: must be < upper on every axis, got lower={self.lower}, upper={self.upper}")
        self.bias = bias
        self.n = n

    def apply(self, u_c: np.ndarray, t: float) -> ActuatorOutput:
        """Applied force for commanded ``u_c`` (n, 3) N NEU at time ``t`` s."""
        return self.apply_with_bias(u_c, self.bias.value(t))

    def apply_with_bias(self, u_c: np.ndarray, f: np.ndarray) -> ActuatorOutput:
        """As :meth:`apply` with the bias ``f`` (n, 3) already evaluated (or ``(m, n, 3)`` for m
        times at once; the result is elementwise and equals ``apply`` row by row)."""
        raw = self.effectiveness * u_c + f
        u = np.minimum(np.maximum(raw, self.lower), self.upper)
        return ActuatorOutput(u=u, saturated=(raw < self.lower) | (raw > self.upper))
