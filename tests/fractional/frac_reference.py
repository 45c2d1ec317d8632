"""Closed-form references for the fractional tests (Mittag-Leffler via pymittagleffler)."""

from __future__ import annotations

import ctypes
import ctypes.util
import itertools
import math

import numpy as np
from pymittagleffler import mittag_leffler


def ml(z: np.ndarray, alpha: float, beta: float = 1.0) -> np.ndarray:
    """Real Mittag-Leffler ``E_{alpha,beta}(z)`` for real z (pymittagleffler)."""
    v = mittag_leffler(np.asarray(z, dtype=float), alpha, beta)
    v = np.asarray(v)
    assert np.all(np.abs(v.imag) <= 1e-12 * np.maximum(1.0, np.abs(v.real)))
    return v.real


def relax(t: np.ndarray, a: float) -> np.ndarray:
    """Solution of ``D^a y = -y, y(0) = 1``: ``E_a(-t**a)``."""
    return ml(-(np.asarray(t, dtype=float) ** a), a)


def rl_power(t: np.ndarray, p: float, b: float) -> np.ndarray:
    """``I^b t**p = Gamma(p+1)/Gamma(p+1+b) t**(p+b)``."""
    return math.gamma(p + 1) / math.gamma(p + 1 + b) * np.asarray(t, dtype=float) ** (p + b)


def caputo_power(t: np.ndarray, p: float, a: float) -> np.ndarray:
    """``D^a t**p = Gamma(p+1)/Gamma(p+1-a) t**(p-a)`` (Caputo, p > 0)."""
    return math.gamma(p + 1) / math.gamma(p + 1 - a) * np.asarray(t, dtype=float) ** (p - a)


def c_tgamma(x: float) -> float:
    """The C library's ``tgamma`` called directly (independently of fomuav_link's ``_libm``):
    what the FMU's C code computes. Needs a libm shared object (every Linux/macOS has one)."""
    fn = ctypes.CDLL(ctypes.util.find_library("m")).tgamma
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
    return fn(float(x))


def observed_order(errors: list[float], ratio: float = 2.0) -> list[float]:
    """``log(e_k / e_{k+1}) / log(ratio)`` for errors at steps h, h/ratio, ..."""
    return [math.log(e0 / e1) / math.log(ratio) for e0, e1 in itertools.pairwise(errors)]
