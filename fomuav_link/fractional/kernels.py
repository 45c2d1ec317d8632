"""Quadrature weights of the fractional operators (dimensionless, per lag m).

All weights are functions of the lag ``m = 0, 1, 2, ...`` in steps (``m = 0``
is the most recent interval or sample) and are scaled by the caller with the
power of ``dt`` given in each docstring.

Product integration of the RL integral ``I^b g(t) = 1/Gamma(b) int_0^t
(t-tau)**(b-1) g(tau) dtau`` (0 < b <= 1) with ``g`` linear on the interval at
lag m, ``g = a_m`` at its start and ``b_m`` at its end: the interval
contributes ``dt**b * (A_m * a_m + B_m * b_m)`` with::

    A_m = ( m**(b+1) - (m - b) * (m+1)**b ) / Gamma(b+2)        (start value)
    B_m = ( (m+1)**(b+1) - m**b * (m + b + 1) ) / Gamma(b+2)     (end value)
    A_0 = b / Gamma(b+2),   B_0 = 1 / Gamma(b+2)

These closed forms lose ~m**2 ulps to cancellation, so for ``m >= 4`` the
same quantities come from their convergent series in ``x = 1/m``
(``Gamma(b+2) A_m = m**(b+1) sum_{k=2}^{40} (b C(b,k-1) - C(b,k)) x**k`` and
``Gamma(b+2) B_m = m**(b+1) sum_{k=2}^{40} C(b+1,k) x**k``, Horner from
k = 40 down, truncation < 1e-22 relative); ``C(.,k)`` are binomial
coefficients from ``C(c,0) = 1, C(c,k) = C(c,k-1) (c-k+1)/k``.

The rectangle (piecewise-constant) weights are ``R_m = A_m + B_m =
((m+1)**b - m**b)/Gamma(b+1)``, computed as ``m**b expm1(b log1p(1/m))
/ Gamma(b+1)`` (``R_0 = 1/Gamma(b+1)``); the L1 weights of the Caputo
derivative of order ``a`` are the rectangle weights of ``b = 1 - a``.
Grunwald-Letnikov weights ``w_k = (-1)**k C(a, k)`` (``w_0 = 1``,
``w_k = w_{k-1} (1 - (a+1)/k)``).

libm contract (what the FMU's C code reproduces bit for bit): every
``pow``, ``exp``, ``expm1`` and ``log1p`` here is the C library's, called
elementwise through Python's ``math`` (never numpy's SIMD versions, which
differ from libm in the last bit for ~5 % of ``pow`` arguments), at every
lag; ``Gamma`` is libm's ``tgamma`` (``_libm.tgamma``; CPython's
``math.gamma`` is its own code). The series coefficients ``(k+1)/(k+2)!``
are exact rationals rounded once (Python's int/int division; C divides two
exactly representable doubles, ``(k+2)! <= 21!`` being exact in binary64).
"""

from __future__ import annotations

import math

import numpy as np

from ._libm import tgamma

__all__ = [
    "trapezoid_weights",
    "rectangle_weights",
    "l1_weights",
    "gl_weights",
    "phi_start",
    "phi_end",
    "phi_const",
    "exp_libm",
    "pow_libm",
]

_SERIES_FROM = 4
_SERIES_TERMS = 40  # highest power of x = 1/m kept


def _binomials(c: float, kmax: int) -> list[float]:
    out = [1.0]
    for k in range(1, kmax + 1):
        out.append(out[-1] * (c - k + 1) / k)
    return out


def _vec(fn):
    """``fn`` (a ``math`` function) applied elementwise: C libm results, not numpy SIMD."""
    return lambda x, *args: np.array([fn(float(v), *args) for v in np.ravel(x)]).reshape(np.shape(x))


_M_POW, _M_EXPM1, _M_LOG1P, _M_EXP = _vec(math.pow), _vec(math.expm1), _vec(math.log1p), _vec(math.exp)


def _trapezoid_part(b: float, m: np.ndarray, pw) -> tuple[np.ndarray, np.ndarray]:
    g2 = tgamma(b + 2.0)
    A = np.empty_like(m)
    B = np.empty_like(m)
    low = m < _SERIES_FROM
    ml = m[low]
    A[low] = (pw(ml, b + 1.0) - (ml - b) * pw(ml + 1.0, b)) / g2
    B[low] = (pw(ml + 1.0, b + 1.0) - pw(ml, b) * (ml + b + 1.0)) / g2
    if np.any(~low):
        mh = m[~low]
        x = 1.0 / mh
        cb = _binomials(b, _SERIES_TERMS)
        cb1 = _binomials(b + 1.0, _SERIES_TERMS)
        sa = np.zeros_like(mh)
        sb = np.zeros_like(mh)
        for k in range(_SERIES_TERMS, 1, -1):  # Horner, highest power first
            sa = (sa + (b * cb[k - 1] - cb[k])) * x
            sb = (sb + cb1[k]) * x
        sa = sa * x  # the loop left x**1 .. ; series starts at x**2
        sb = sb * x
        scale = pw(mh, b + 1.0) / g2
        A[~low] = scale * sa
        B[~low] = scale * sb
    return A, B


def trapezoid_weights(b: float, m_start: int, m_stop: int) -> tuple[np.ndarray, np.ndarray]:
    """Product-trapezoid weights ``(A_m, B_m)`` for lags ``m_start <= m < m_stop``.

    Args:
        b: order of the RL integral, 0 < b <= 1.
        m_start, m_stop: integer lag range (steps).

    Returns:
        Two float arrays of shape ``(m_stop - m_start,)``: the weight of the
        interval's start value and of its end value; multiply by ``dt**b``.
        libm ``pow`` and ``tgamma`` at every lag (module docstring), so that C
        reproduces them bit for bit.
    """
    return _trapezoid_part(b, np.arange(m_start, m_stop, dtype=float), _M_POW)


def _rectangle_part(b: float, m: np.ndarray, pw, em1, l1p) -> np.ndarray:
    g1 = tgamma(b + 1.0)
    out = np.empty_like(m)
    pos = m > 0
    out[~pos] = 1.0 / g1
    mp = m[pos]
    out[pos] = pw(mp, b) * em1(b * l1p(1.0 / mp)) / g1
    return out


def rectangle_weights(b: float, m_start: int, m_stop: int) -> np.ndarray:
    """Piecewise-constant product weights ``R_m = ((m+1)**b - m**b)/Gamma(b+1)``.

    Shape ``(m_stop - m_start,)``; multiply by ``dt**b``. ``b`` in (0, 1].
    libm at every lag (as trapezoid_weights).
    """
    return _rectangle_part(b, np.arange(m_start, m_stop, dtype=float), _M_POW, _M_EXPM1, _M_LOG1P)


def l1_weights(a: float, m_start: int, m_stop: int) -> np.ndarray:
    """L1 weights of the Caputo derivative of order ``a`` (0 < a < 1).

    ``D^a y(t_n) ~ dt**(-a) * sum_m L_m (y_{n-m} - y_{n-m-1})`` with
    ``L_m = ((m+1)**(1-a) - m**(1-a))/Gamma(2-a)``. Shape ``(m_stop - m_start,)``.
    """
    return rectangle_weights(1.0 - a, m_start, m_stop)


def gl_weights(a: float, n: int) -> np.ndarray:
    """Grunwald-Letnikov weights ``w_k = (-1)**k C(a, k)``, k = 0..n-1, shape ``(n,)``."""
    out = np.empty(n)
    w = 1.0
    for k in range(n):
        if k > 0:
            w = w * (1.0 - (a + 1.0) / k)
        out[k] = w
    return out


# --- exponential-mode interval integrals (used by the SOE far field) -------------

_PHI_SERIES_BELOW = 1.0
_PHI_TERMS = 20


def _phi_series(z: np.ndarray, coef: list[float]) -> np.ndarray:
    s = np.full_like(z, coef[-1])
    for d in reversed(coef[:-1]):  # Horner in (-z), highest power first
        s = s * (-z) + d
    return s


def _phi(z: np.ndarray, coef: list[float], closed) -> np.ndarray:
    z = np.asarray(z, dtype=float)
    out = [float(_phi_series(np.array(v), coef)) if v < _PHI_SERIES_BELOW else closed(float(v)) for v in np.ravel(z)]
    return np.array(out).reshape(z.shape)


def phi_start(z: np.ndarray) -> np.ndarray:
    """``int_0^1 exp(-z r) r dr`` (weight of an interval's START value), z >= 0.

    ``z = s*dt``; an interval whose end lies at lag ``u0`` contributes
    ``exp(-s u0) * dt * (phi_start(z) g_start + phi_end(z) g_end)`` to the
    mode ``int exp(-s (t - tau)) g(tau) dtau``. Series ``sum_{k=0}^{19}
    (-z)**k (k+1)/(k+2)!`` (Horner) for ``z < 1``, else
    ``(-expm1(-z) - z exp(-z)) / z**2`` (libm, elementwise).
    """
    coef = [(k + 1) / math.factorial(k + 2) for k in range(_PHI_TERMS)]
    return _phi(z, coef, lambda v: (-math.expm1(-v) - v * math.exp(-v)) / (v * v))


def phi_end(z: np.ndarray) -> np.ndarray:
    """``int_0^1 exp(-z r) (1 - r) dr`` (weight of an interval's END value), z >= 0.

    Series ``sum_{k=0}^{19} (-z)**k / (k+2)!`` (Horner) for ``z < 1``, else
    ``(z + expm1(-z)) / z**2`` (libm, elementwise).
    """
    coef = [1.0 / math.factorial(k + 2) for k in range(_PHI_TERMS)]
    return _phi(z, coef, lambda v: (v + math.expm1(-v)) / (v * v))


def phi_const(z: np.ndarray) -> np.ndarray:
    """``int_0^1 exp(-z r) dr = -expm1(-z)/z`` (1 at z = 0): piecewise-constant intervals (libm)."""
    z = np.asarray(z, dtype=float)
    return np.array([-math.expm1(-v) / v if v > 0 else 1.0 for v in np.ravel(z)]).reshape(z.shape)


def exp_libm(x: np.ndarray) -> np.ndarray:
    """``exp`` elementwise through libm (``math.exp``), as the C code computes it."""
    return _M_EXP(np.asarray(x, dtype=float))


def pow_libm(x: np.ndarray, y: float) -> np.ndarray:
    """``x ** y`` elementwise through libm (``math.pow``, ``x >= 0``), as the C code computes it
    (numpy's power differs from it in the last bit for ~5 % of arguments here, and takes
    ``sqrt`` for ``y = 0.5``)."""
    return _M_POW(np.asarray(x, dtype=float), float(y))
