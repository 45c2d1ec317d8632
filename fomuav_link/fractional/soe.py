"""Sum-of-exponentials (SOE) approximation of the Riemann-Liouville kernel.

The kernel of the RL integral of order ``beta`` (0 < beta < 1) is::

    K(t) = t**(beta - 1) / Gamma(beta)                       t > 0, 1/s**(1-beta)

and it is completely monotone: with ``s = exp(x)`` in its Laplace
representation (Beylkin & Monzon 2005/2010, McLean 2016)::

    K(t) = (sin(pi*beta)/pi) * integral_{-inf}^{inf} exp((1-beta)*x) * exp(-t*exp(x)) dx

:func:`build_soe` discretises that integral with the trapezoid rule in ``x``
and lumps the slow tail in closed form, giving ``K(t) ~ sum_l w_l exp(-s_l t)``
with relative error ``<= tol`` for every ``t`` in ``[n_near*dt, horizon]``.

C-ready construction (the FMU's C code rebuilds the identical table)
=====================================================================

Everything is IEEE double; ``log, exp, expm1, sin, sqrt, tgamma, floor,
pow`` are the C99 ``<math.h>`` functions (Python's ``math`` module calls the
same libm; ``tgamma`` is called through ctypes, see ``_libm.py``: CPython's
``math.gamma`` is not libm's). Inputs: ``beta`` in (0, 1), ``dt > 0``, ``horizon >
n_near*dt``, ``tol`` in (0, 1e-2], ``n_near`` an integer >= 1 (default
``N_NEAR = 10``). Steps, in this order::

    (1)  t_min  = n_near * dt
    (2)  c      = sin(M_PI * beta) / M_PI
    (3)  eps    = tol / 4                    budget of each of the 3 error sources
    --- trapezoid step hx (strip of analyticity |Im x| < d, d = pi/2 - delta;
        relative discretisation error <= 2 (cos d)**(beta-1) / (exp(2 pi d/hx) - 1))
    (4)  L0     = log(2 / eps)
    (5)  hx0    = M_PI * M_PI / L0
    (6)  delta  = (1 - beta) * hx0 / (2 * M_PI)
    (7)  hx     = 2 * M_PI * (M_PI / 2 - delta) / log(1 + 2 * pow(sin(delta), beta - 1) / eps)
    --- upper truncation (nodes with s*t_min >= sigma_hi are dropped;
        relative error <= 2 hx sigma_hi**(1-beta) exp(-sigma_hi) / Gamma(1-beta))
    (8)  Lh       = log(2 * hx / (eps * tgamma(1 - beta)))
    (9)  sigma_hi = Lh + (1 - beta) * log(2 * Lh)
    (10) x_hi     = log(sigma_hi / t_min)
    --- slow tail: all trapezoid nodes x_c - j*hx, j = 1, 2, ... (to -infinity)
        are replaced by the 2-point Gauss rule of their measure; relative error
        <= sigma_c**(5-beta) / (24 Gamma(2-beta)) with sigma_c = exp(x_c)*horizon
    (11) sigma_c = pow(24 * eps * tgamma(2 - beta), 1 / (5 - beta))
    (12) x_c     = log(sigma_c / horizon)
    --- explicit nodes, l = 0 .. N-1
    (13) N      = (int) floor((x_hi - x_c) / hx) + 1
    (14) x_l    = x_c + l * hx              (a product, never a running sum)
    (15) s_l    = exp(x_l)                  1/s
    (16) w_l    = c * hx * exp((1 - beta) * x_l)
    --- the two lumped tail modes (closed form, no linear algebra)
    (17) mu_k   = 1 / expm1((1 - beta + k) * hx),  k = 0, 1, 2, 3
                  (= sum_{j>=1} exp(-(1-beta+k) j hx), moments of the tail in
                   units of S_c = exp(x_c))
    (18) D      = mu0 * mu2 - mu1 * mu1
    (19) p      = (mu1 * mu2 - mu0 * mu3) / D
    (20) q      = (mu1 * mu3 - mu2 * mu2) / D     roots of r*r + p*r + q = 0
    (21) r_big  = (-p + sqrt(p * p - 4 * q)) / 2
    (22) r_sml  = q / r_big
    (23) v_big  = (mu1 - r_sml * mu0) / (r_big - r_sml)
    (24) v_sml  = mu0 - v_big
    (25) S_c    = exp(x_c);  A = c * hx * exp((1 - beta) * x_c)
    (26) tail rates  S_c * r_sml, S_c * r_big;  tail weights A * v_sml, A * v_big
    --- the table, rates ascending
    (27) rates   = [S_c*r_sml, S_c*r_big, s_0, s_1, ..., s_{N-1}]
         weights = [A*v_sml,  A*v_big,  w_0, w_1, ..., w_{N-1}]
         size    = N + 2

Each bound is a property of the exact integrand (positive, analytic in the
strip, integrals in closed form), so the three sources add to at most
``3*eps = 0.75*tol``; the achieved error measured on a dense log grid is kept
in :attr:`SOETable.max_rel_error` (not part of the C contract). Beyond
``horizon`` the error is not controlled (it grows slowly with ``t``): choose a
horizon at least as long as the run.

The discrete table of :func:`build_soe_gl` (Grunwald-Letnikov history weights,
Python only) uses the same grid with the weights multiplied by
``rho(y) = (y/expm1(y))**beta``; see its docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ._libm import tgamma

__all__ = ["SOETable", "build_soe", "build_soe_gl", "rl_kernel", "gl_history_weights", "N_NEAR"]

N_NEAR = 10
"""Default number of near-field steps treated exactly (lags ``m < N_NEAR``)."""

_GRID_POINTS = 4096
_TOL_MAX = 1e-2
_GL_SWITCH = 10_000


@dataclass(frozen=True)
class SOETable:
    """``K(t) ~ sum_l weights[l] * exp(-rates[l] * t)`` on ``[n_near*dt, horizon]``.

    Fields:
        beta: kernel order, 0 < beta < 1.
        dt: step (s) the table is built for.
        horizon: longest lag (s) with controlled error.
        tol: requested relative error.
        n_near: lags ``m < n_near`` steps are handled exactly by the caller.
        rates: (L,) decay rates in 1/s, ascending.
        weights: (L,) positive weights; for ``kind == "rl"`` they carry the
            units of ``K`` (s**(beta-1)); for ``kind == "gl"`` they are
            dimensionless (they approximate a sequence, see build_soe_gl).
        max_rel_error: max relative error measured on a dense log grid of
            4096 points in ``[n_near*dt, horizon]`` (integer steps for "gl").
        kind: ``"rl"`` (continuous kernel) or ``"gl"`` (GL history sequence).
    """

    beta: float
    dt: float
    horizon: float
    tol: float
    n_near: int
    rates: np.ndarray
    weights: np.ndarray
    max_rel_error: float
    kind: str = "rl"

    @property
    def size(self) -> int:
        """Number of exponentials L."""
        return int(self.rates.shape[0])

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """The SOE sum at times ``t`` (s), any shape."""
        t = np.asarray(t, dtype=float)
        return np.sum(self.weights * np.exp(-np.multiply.outer(t, self.rates)), axis=-1)


def rl_kernel(beta: float, t: np.ndarray) -> np.ndarray:
    """The exact kernel ``t**(beta-1)/Gamma(beta)`` for ``t > 0`` (s)."""
    t = np.asarray(t, dtype=float)
    return np.exp((beta - 1.0) * np.log(t) - math.lgamma(beta))


def gl_history_weights(beta: float, k: np.ndarray) -> np.ndarray:
    """``c_k = Gamma(k+beta)/(Gamma(beta) Gamma(k+1))`` for integers ``k >= 0``.

    These are the coefficients of ``(1-x)**(-beta)``; with ``beta = 1 - a`` they
    are the partial sums of the GL weights of order ``a``. Relative accuracy
    ~1e-14 at every k: the recursion ``c_k = c_{k-1} (k-1+beta)/k`` in long
    double for ``k < 10**4``, the asymptotic expansion
    ``k**(beta-1)/Gamma(beta) * (1 + (beta-1) beta/(2k)
    + C(beta-1, 2) (3 beta**2 - beta)/(12 k**2))`` beyond (its next term is
    below 1e-15 there). scipy's ``poch`` and ``gammaln`` lose up to 1e-11.
    """
    k = np.asarray(k, dtype=float)
    out = np.empty_like(k)
    small = k < _GL_SWITCH
    if np.any(small):
        kk = np.arange(1, _GL_SWITCH, dtype=np.longdouble)
        b = np.longdouble(beta)
        table = np.concatenate([[np.longdouble(1.0)], np.cumprod((kk - 1 + b) / kk)]).astype(float)
        out[small] = table[k[small].astype(np.int64)]
    big = ~small
    if np.any(big):
        from scipy import special

        kb = k[big]
        c2 = (beta - 1.0) * (beta - 2.0) / 2.0
        lead = np.exp((beta - 1.0) * np.log(kb) - special.gammaln(beta))
        out[big] = lead * (1.0 + (beta - 1.0) * beta / (2.0 * kb) + c2 * (3.0 * beta * beta - beta) / (12.0 * kb * kb))
    return out


def _check(beta: float, dt: float, horizon: float, tol: float, n_near: int) -> None:
    if not (isinstance(beta, (int, float)) and math.isfinite(beta) and 0.0 < beta < 1.0):
        raise ConfigError(f"beta must be a float in (0, 1), got {beta!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"dt must be a finite float > 0, got {dt!r}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0.0 < tol <= _TOL_MAX):
        raise ConfigError(f"tol must be in (0, {_TOL_MAX}], got {tol!r}")
    if isinstance(n_near, bool) or not isinstance(n_near, int) or n_near < 1:
        raise ConfigError(f"n_near must be an integer >= 1, got {n_near!r}")
    if not (isinstance(horizon, (int, float)) and math.isfinite(horizon) and horizon > n_near * dt):
        raise ConfigError(f"horizon must be a finite float > n_near*dt = {n_near * dt!r} s, got {horizon!r}")


def _grid(beta: float, dt: float, horizon: float, tol: float, n_near: int, rho_exp: float):
    """Steps (1)-(16) of the module docstring; returns (c, eps, hx, x_c, x_l, w_l)."""
    t_min = n_near * dt  # (1)
    c = math.sin(math.pi * beta) / math.pi  # (2)
    eps = tol / 4.0  # (3)
    L0 = math.log(2.0 / eps)  # (4)
    hx0 = math.pi * math.pi / L0  # (5)
    delta = (1.0 - beta) * hx0 / (2.0 * math.pi) if rho_exp == beta - 1.0 else hx0 / (2.0 * math.pi)
    hx = 2.0 * math.pi * (math.pi / 2.0 - delta) / math.log(1.0 + 2.0 * math.pow(math.sin(delta), rho_exp) / eps)  # (7)
    Lh = math.log(2.0 * hx / (eps * tgamma(1.0 - beta)))  # (8)
    sigma_hi = Lh + (1.0 - beta) * math.log(2.0 * Lh)  # (9)
    x_hi = math.log(sigma_hi / t_min)  # (10)
    sigma_c = math.pow(24.0 * eps * tgamma(2.0 - beta), 1.0 / (5.0 - beta))  # (11)
    x_c = math.log(sigma_c / horizon)  # (12)
    n = int(math.floor((x_hi - x_c) / hx)) + 1  # (13)
    x_l = [x_c + l * hx for l in range(n)]  # (14)
    w_l = [c * hx * math.exp((1.0 - beta) * x) for x in x_l]  # (16)
    return c, eps, hx, x_c, x_l, w_l


def _gauss2(mu0: float, mu1: float, mu2: float, mu3: float):
    """Steps (18)-(24): 2-point Gauss rule of a positive measure from 4 moments."""
    D = mu0 * mu2 - mu1 * mu1  # (18)
    p = (mu1 * mu2 - mu0 * mu3) / D  # (19)
    q = (mu1 * mu3 - mu2 * mu2) / D  # (20)
    r_big = (-p + math.sqrt(p * p - 4.0 * q)) / 2.0  # (21)
    r_sml = q / r_big  # (22)
    v_big = (mu1 - r_sml * mu0) / (r_big - r_sml)  # (23)
    v_sml = mu0 - v_big  # (24)
    return r_sml, r_big, v_sml, v_big


def _max_rel_error(rates, weights, t, exact) -> float:
    approx = np.zeros_like(t)
    for r, w in zip(rates, weights):  # ordered sum, slow modes first
        approx += w * np.exp(-r * t)
    return float(np.max(np.abs(approx - exact) / exact))


def build_soe(beta: float, dt: float, horizon: float, tol: float = 1e-10, n_near: int = N_NEAR) -> SOETable:
    """Build the C-reproducible SOE table of ``t**(beta-1)/Gamma(beta)``.

    Args:
        beta: kernel order, 0 < beta < 1 (the RL integral I^beta; the Caputo
            derivative D^a uses beta = 1 - a).
        dt: step (s), > 0.
        horizon: longest lag (s) to approximate, > n_near*dt.
        tol: relative error target in (0, 1e-2].
        n_near: lags below ``n_near*dt`` are the caller's exact near field.

    Returns:
        SOETable with ``size = N + 2`` exponentials, built by steps (1)-(27)
        of the module docstring, literally.

    Raises:
        ConfigError: an argument outside its range (the message names it).
    """
    _check(beta, dt, horizon, tol, n_near)
    c, _eps, hx, x_c, x_l, w_l = _grid(beta, dt, horizon, tol, n_near, beta - 1.0)
    s_l = [math.exp(x) for x in x_l]  # (15)
    mu = [1.0 / math.expm1((1.0 - beta + k) * hx) for k in range(4)]  # (17)
    r_sml, r_big, v_sml, v_big = _gauss2(*mu)
    S_c = math.exp(x_c)  # (25)
    A = c * hx * math.exp((1.0 - beta) * x_c)
    rates = np.array([S_c * r_sml, S_c * r_big] + s_l)  # (26), (27)
    weights = np.array([A * v_sml, A * v_big] + w_l)
    t = n_near * dt * np.exp(np.linspace(0.0, math.log(horizon / (n_near * dt)), _GRID_POINTS))
    err = _max_rel_error(rates, weights, t, rl_kernel(beta, t))
    return SOETable(float(beta), float(dt), float(horizon), float(tol), n_near, rates, weights, err, "rl")


def build_soe_gl(beta: float, dt: float, horizon: float, tol: float = 1e-10, n_near: int = N_NEAR) -> SOETable:
    """SOE of the GL history sequence ``c_k = Gamma(k+beta)/(Gamma(beta) k!)``.

    ``c_k ~ sum_l weights[l] * exp(-rates[l] * k * dt)`` for integer
    ``k in [n_near, horizon/dt]``, relative error ``<= tol``. Python only (used
    by GLStepper; not part of the C contract), but still closed form:

    ``c_k = (sin(pi beta)/pi) * integral exp((1-beta) x) exp(-k y) rho(y) dx``
    with ``y = exp(x)`` and ``rho(y) = (y/expm1(y))**beta`` (from the Beta
    integral of Gamma(k+beta)/Gamma(k+1) with ``u = exp(-y)``). Steps (1)-(16)
    run with ``dt = 1`` (lags in steps) except that ``|rho| <= (cos d)**(-beta)``
    in the strip changes step (6)-(7) to ``delta = hx0/(2 pi)`` and
    ``pow(sin(delta), -1)``; the weights are ``w_l * rho(exp(x_l))``. The tail
    moments ``sum_{j>=1} W_j y_j**k`` (k = 0..3) are summed explicitly until
    the terms fall below 1e-18 of the sum, then lumped by steps (18)-(24).
    Rates are returned in 1/s (``y_l/dt``) so that the table reads like the
    continuous one.
    """
    _check(beta, dt, horizon, tol, n_near)
    n_h = horizon / dt
    c, _eps, hx, x_c, x_l, w_l = _grid(beta, 1.0, n_h, tol, n_near, -1.0)

    def rho(y: float) -> float:
        return 1.0 if y < 1e-300 else math.pow(y / math.expm1(y), beta)

    y_l = [math.exp(x) for x in x_l]
    W_l = [w * rho(y) for w, y in zip(w_l, y_l)]
    S_c = math.exp(x_c)
    mu = [0.0, 0.0, 0.0, 0.0]
    j = 1
    while True:
        x = x_c - j * hx
        r = math.exp(x) / S_c
        term = c * hx * math.exp((1.0 - beta) * x) * rho(math.exp(x))
        for k in range(4):
            mu[k] += term * r**k
        if term < 1e-18 * mu[0]:
            break
        j += 1
    r_sml, r_big, v_sml, v_big = _gauss2(*mu)
    rates = np.array([S_c * r_sml, S_c * r_big] + y_l) / dt
    weights = np.array([v_sml, v_big] + W_l)
    k = np.unique(np.round(n_near * np.exp(np.linspace(0.0, math.log(n_h / n_near), _GRID_POINTS))))
    err = _max_rel_error(rates * dt, weights, k, gl_history_weights(beta, k))
    return SOETable(float(beta), float(dt), float(horizon), float(tol), n_near, rates, weights, err, "gl")
