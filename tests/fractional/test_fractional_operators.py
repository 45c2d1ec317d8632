"""RLIntegral and CaputoDerivative against closed forms; convergence orders."""

from __future__ import annotations

import math

import numpy as np
import pytest
from frac_reference import caputo_power, observed_order, rl_power

from fomuav_link.fractional import CaputoDerivative, RLIntegral


def _rl_error(b: float, h: float, memory: str, p: float = 2.0, T: float = 2.0) -> float:
    n = int(round(T / h))
    op = RLIntegral(b, h, (), memory=memory)
    out = np.array([op.push((k * h) ** p) for k in range(n + 1)])
    return float(np.max(np.abs(out - rl_power(np.arange(n + 1) * h, p, b))))


@pytest.mark.parametrize("b", [0.3, 0.9])
@pytest.mark.parametrize("memory", ["soe", "full"])
def test_rl_integral_of_t_squared_converges_at_order_two(b, memory):
    # g = t**2 is smooth, so the linear interpolant is O(h**2) everywhere and
    # the product trapezoid's order is exactly 2 (no start-up singularity)
    errs = [_rl_error(b, h, memory) for h in (0.02, 0.01, 0.005)]
    assert errs[-1] < 1e-4
    for q in observed_order(errs):
        assert q == pytest.approx(2.0, abs=0.05)


@pytest.mark.parametrize("b", [0.1, 0.5, 0.9])
def test_rl_integral_is_exact_for_piecewise_linear_zoh_inputs(b):
    # unit step switched on at t0 = 0.37 s (a grid point): the interval ending
    # at t0 holds 0 and the next one starts at 1 (different values either side)
    h, k0, n = 0.01, 37, 3000
    op = RLIntegral(b, h, (), memory="soe", horizon=60.0)
    out = []
    for k in range(n):
        g = 1.0 if k >= k0 else 0.0
        out.append(op.step(g, g))
    t = (np.arange(n) + 1) * h
    exact = np.where(t > k0 * h, np.maximum(t - k0 * h, 0.0) ** b / math.gamma(b + 1), 0.0)
    assert np.max(np.abs(np.array(out) - exact)) <= 1e-10 * np.max(exact)
    # and a ramp that starts at t0: exact I^b of (t - t0)_+
    op.reset()
    out = [op.step(max(k - k0, 0) * h, max(k + 1 - k0, 0) * h) for k in range(n)]
    exact = np.maximum(t - k0 * h, 0.0) ** (b + 1) / math.gamma(b + 2)
    assert np.max(np.abs(np.array(out) - exact)) <= 1e-10 * np.max(exact)


def test_order_one_is_the_plain_trapezoid_rule():
    h = 0.01
    op = RLIntegral(1.0, h, (3,))
    g = np.stack([np.sin(np.arange(500) * h), np.arange(500) * h, np.ones(500)], axis=1)
    out = np.array([op.push(x) for x in g])
    trap = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * h * (g[1:] + g[:-1]), axis=0)])
    np.testing.assert_allclose(out, trap, rtol=1e-13, atol=1e-15)
    assert op.n_exponentials == 0


def _caputo_error(a: float, h: float, memory: str, T: float = 1.0) -> float:
    n = int(round(T / h))
    op = CaputoDerivative(a, h, (), memory=memory)
    out = np.array([op.push((k * h) ** 2) for k in range(n + 1)])
    return float(np.max(np.abs(out[1:] - caputo_power(np.arange(1, n + 1) * h, 2.0, a))))


@pytest.mark.parametrize("a", [0.3, 0.7])
def test_caputo_l1_of_t_squared_converges_at_order_two_minus_a(a):
    # y = t**2 is smooth: the L1 truncation error is C h**(2-a) uniformly
    errs = [_caputo_error(a, h, "soe") for h in (0.02, 0.01, 0.005, 0.0025)]
    assert errs[-1] < 1e-2
    q = observed_order(errs)[-1]
    assert q == pytest.approx(2.0 - a, abs=0.08)


@pytest.mark.parametrize("a", [0.2, 0.9])
def test_caputo_soe_matches_full(a):
    h, n = 0.01, 4000
    t = np.arange(n) * h
    y = np.sin(1.3 * t) + 0.1 * t
    s, f = CaputoDerivative(a, h, ()), CaputoDerivative(a, h, (), memory="full")
    ds = np.array([s.push(v) for v in y])
    df = np.array([f.push(v) for v in y])
    assert np.max(np.abs(ds - df)) <= 1e-10 * np.max(np.abs(df))
    assert s.n_exponentials > 0 and f.n_exponentials == 0


def test_caputo_of_a_constant_is_zero_and_first_push_returns_zero():
    op = CaputoDerivative(0.5, 0.1, (2,))
    assert np.array_equal(op.push([3.0, -1.0]), np.zeros(2))
    for _ in range(50):
        assert np.array_equal(op.push([3.0, -1.0]), np.zeros(2))
    assert op.n == 50


def test_rl_of_derivative_order_complement_documented():
    # the article's D^(a-1) is I^(1-a): the operators module says so
    from fomuav_link.fractional import operators

    assert "D^(a-1)" in operators.__doc__ and "I^(1-a)" in operators.__doc__
