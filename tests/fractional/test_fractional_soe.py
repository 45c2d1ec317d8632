"""SOE tables: accuracy on a dense grid, size, C-reproducibility, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from frac_reference import c_tgamma

from fomuav_link.errors import ConfigError
from fomuav_link.fractional import build_soe, build_soe_gl

CASES = [
    (0.9, 1e-3, 60.0, 1e-10),
    (0.1, 1e-2, 60.0, 1e-10),
    (0.5, 1e-3, 3600.0, 1e-10),
    (0.99, 1e-3, 60.0, 1e-10),
    (0.01, 1e-4, 600.0, 1e-8),
    (0.3, 1e-3, 86400.0, 1e-12),
    (0.9, 1.0, 3600.0, 1e-6),
]


def _dense_grid(t0: float, t1: float, n: int = 20011) -> np.ndarray:
    # log grid plus the end points; 20011 points (not the builder's 4096 grid)
    return np.concatenate([[t0], t0 * (t1 / t0) ** ((np.arange(n) + 0.5) / n), [t1]])


def _soe_sum(rates: np.ndarray, weights: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    for r, w in zip(rates, weights):
        out += w * np.exp(-r * t)
    return out


@pytest.mark.parametrize("beta,dt,horizon,tol", CASES)
def test_kernel_relative_error_within_tol_on_dense_grid(beta, dt, horizon, tol):
    T = build_soe(beta, dt, horizon, tol)
    t = _dense_grid(T.n_near * dt, horizon)
    exact = np.exp((beta - 1.0) * np.log(t) - math.lgamma(beta))
    err = np.max(np.abs(_soe_sum(T.rates, T.weights, t) - exact) / exact)
    assert err <= tol
    assert T.max_rel_error <= tol
    assert np.all(T.weights > 0) and np.all(T.rates > 0)
    assert np.all(np.diff(T.rates) > 0)
    assert T.size == len(T.rates) == len(T.weights)


def test_sizes_of_the_contract_cases_are_in_the_expected_range():
    a = build_soe(0.9, 1e-3, 60.0, 1e-10)
    b = build_soe(0.1, 1e-2, 60.0)
    # the brief asks ~40-100; SPEC section 7 had ~51 at 1e-8 after a Prony merge
    assert 30 <= a.size <= 60
    assert 30 <= b.size <= 60
    assert build_soe(0.9, 1e-3, 86400.0, 1e-10).size <= 100


def test_error_beyond_horizon_is_not_claimed_but_grows_slowly():
    T = build_soe(0.9, 1e-3, 60.0, 1e-10)
    t = np.array([120.0])
    exact = t ** (0.9 - 1) / math.gamma(0.9)
    assert abs(_soe_sum(T.rates, T.weights, t)[0] / exact[0] - 1) < 1e-6


def _transcribed_build(beta: float, dt: float, horizon: float, tol: float, n_near: int = 10):
    """The module docstring's steps (1)-(27), transcribed as C would be (scalar libm)."""
    t_min = n_near * dt
    c = math.sin(math.pi * beta) / math.pi
    eps = tol / 4
    L0 = math.log(2 / eps)
    hx0 = math.pi * math.pi / L0
    delta = (1 - beta) * hx0 / (2 * math.pi)
    hx = 2 * math.pi * (math.pi / 2 - delta) / math.log(1 + 2 * math.pow(math.sin(delta), beta - 1) / eps)
    Lh = math.log(2 * hx / (eps * c_tgamma(1 - beta)))
    sigma_hi = Lh + (1 - beta) * math.log(2 * Lh)
    x_hi = math.log(sigma_hi / t_min)
    sigma_c = math.pow(24 * eps * c_tgamma(2 - beta), 1 / (5 - beta))
    x_c = math.log(sigma_c / horizon)
    N = int(math.floor((x_hi - x_c) / hx)) + 1
    mu = [1 / math.expm1((1 - beta + k) * hx) for k in range(4)]
    D = mu[0] * mu[2] - mu[1] * mu[1]
    p = (mu[1] * mu[2] - mu[0] * mu[3]) / D
    q = (mu[1] * mu[3] - mu[2] * mu[2]) / D
    r_big = (-p + math.sqrt(p * p - 4 * q)) / 2
    r_sml = q / r_big
    v_big = (mu[1] - r_sml * mu[0]) / (r_big - r_sml)
    v_sml = mu[0] - v_big
    S_c = math.exp(x_c)
    A = c * hx * math.exp((1 - beta) * x_c)
    rates = [S_c * r_sml, S_c * r_big]
    weights = [A * v_sml, A * v_big]
    for l in range(N):
        x = x_c + l * hx
        rates.append(math.exp(x))
        weights.append(c * hx * math.exp((1 - beta) * x))
    return rates, weights


@pytest.mark.parametrize("beta,dt,horizon,tol", CASES)
def test_table_is_bit_identical_to_the_documented_formulas(beta, dt, horizon, tol):
    T = build_soe(beta, dt, horizon, tol)
    rates, weights = _transcribed_build(beta, dt, horizon, tol)
    assert T.rates.tolist() == rates
    assert T.weights.tolist() == weights
    assert T.n_near == 10


def test_documented_formulas_are_in_the_docstring():
    from fomuav_link.fractional import soe

    doc = soe.__doc__
    for needle in [
        "eps    = tol / 4",
        "hx     = 2 * M_PI * (M_PI / 2 - delta) / log(1 + 2 * pow(sin(delta), beta - 1) / eps)",
        "sigma_hi = Lh + (1 - beta) * log(2 * Lh)",
        "sigma_c = pow(24 * eps * tgamma(2 - beta), 1 / (5 - beta))",
        "N      = (int) floor((x_hi - x_c) / hx) + 1",
        "mu_k   = 1 / expm1((1 - beta + k) * hx)",
    ]:
        assert needle in doc


def _gl_reference(beta: float, k: np.ndarray) -> np.ndarray:
    kk = np.arange(1, int(k.max()) + 1, dtype=np.longdouble)
    c = np.concatenate([[np.longdouble(1)], np.cumprod((kk - 1 + np.longdouble(beta)) / kk)])
    return c[k.astype(int)].astype(float)


@pytest.mark.parametrize(
    "beta,dt,horizon,tol", [(0.1, 1e-3, 60.0, 1e-10), (0.7, 1e-2, 600.0, 1e-10), (0.95, 1e-3, 30.0, 1e-12)]
)
def test_gl_table_approximates_the_gl_history_sequence(beta, dt, horizon, tol):
    T = build_soe_gl(beta, dt, horizon, tol)
    k = np.unique(np.round(np.geomspace(T.n_near, horizon / dt, 3001)))
    ref = _gl_reference(beta, k)
    approx = _soe_sum(T.rates * dt, T.weights, k)
    assert np.max(np.abs(approx - ref) / ref) <= tol
    assert T.kind == "gl"


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(beta=1.0, dt=1e-3, horizon=60.0), "beta"),
        (dict(beta=0.0, dt=1e-3, horizon=60.0), "beta"),
        (dict(beta=float("nan"), dt=1e-3, horizon=60.0), "beta"),
        (dict(beta=0.5, dt=0.0, horizon=60.0), "dt"),
        (dict(beta=0.5, dt=float("inf"), horizon=60.0), "dt"),
        (dict(beta=0.5, dt=1e-3, horizon=0.005), "horizon"),
        (dict(beta=0.5, dt=1e-3, horizon=60.0, tol=0.5), "tol"),
        (dict(beta=0.5, dt=1e-3, horizon=60.0, tol=-1e-9), "tol"),
        (dict(beta=0.5, dt=1e-3, horizon=60.0, n_near=0), "n_near"),
    ],
)
def test_bad_arguments_raise_config_error_naming_them(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        build_soe(**kwargs)
    with pytest.raises(ValueError, match=match):
        build_soe_gl(**kwargs)
