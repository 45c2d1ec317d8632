"""Fractional-order numerics: kernels, SOE tables, history backends, operators, steppers.

Imports numpy/scipy and, of this project, only ``fomuav_link.errors``.

    build_soe(beta, dt, horizon, tol)          C-reproducible SOE of t**(beta-1)/Gamma(beta)
    RLIntegral(order, dt, shape, memory)       online I^order (product trapezoid)
    RLCascade(order, dt, y0, z0, memory)       y = y0 + I^b f, z = z0 + I^b y fused (the plant's)
    CaputoDerivative(order, dt, shape, memory) online D^order (L1)
    GLStepper, PIStepper                       D^a y = f(t, y) (explicit GL; PECE)

Memory: ``"soe"`` (default), ``"full"``, or ``ShortMemory(window_s=...)``
(biased; see memory.py). The article's ``D^(a-1)`` is ``I^(1-a)``.
"""

from __future__ import annotations

from .cascade import RLCascade
from .memory import MemorySpec, ShortMemory
from .operators import CaputoDerivative, RLIntegral
from .soe import SOETable, build_soe, build_soe_gl
from .steppers import GLStepper, PIStepper

__all__ = [
    "SOETable",
    "build_soe",
    "build_soe_gl",
    "ShortMemory",
    "MemorySpec",
    "RLIntegral",
    "RLCascade",
    "CaputoDerivative",
    "GLStepper",
    "PIStepper",
]
