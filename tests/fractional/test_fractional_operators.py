"""RLIntegral and CaputoDerivative against closed forms; convergence orders."""

from __future__ import annotations

import math

import numpy as np
import pytest
from frac_reference import c_tgamma, caputo_power, observed_order, rl_power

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


def _documented_weights(b: float, m: int) -> tuple[float, float]:
    """kernels.py's docstring: A_m, B_m (closed form below 4, series in 1/m from 4), libm pow."""
    g2 = c_tgamma(b + 2.0)
    if m < 4:
        return (
            (math.pow(m, b + 1) - (m - b) * math.pow(m + 1, b)) / g2,
            (math.pow(m + 1, b + 1) - math.pow(m, b) * (m + b + 1)) / g2,
        )
    cb, cb1 = [1.0], [1.0]
    for k in range(1, 41):
        cb.append(cb[-1] * (b - k + 1) / k)
        cb1.append(cb1[-1] * (b + 1 - k + 1) / k)
    x, sa, sb = 1.0 / m, 0.0, 0.0
    for k in range(40, 1, -1):
        sa = (sa + (b * cb[k - 1] - cb[k])) * x
        sb = (sb + cb1[k]) * x
    scale = math.pow(m, b + 1) / g2
    return scale * (sa * x), scale * (sb * x)


def _documented_phi(z: float) -> tuple[float, float]:
    if z < 1.0:
        ca = [(k + 1) / math.factorial(k + 2) for k in range(20)]
        ce = [1.0 / math.factorial(k + 2) for k in range(20)]
        sa, se = ca[-1], ce[-1]
        for k in range(18, -1, -1):
            sa = sa * (-z) + ca[k]
            se = se * (-z) + ce[k]
        return sa, se
    return (-math.expm1(-z) - z * math.exp(-z)) / (z * z), (z + math.expm1(-z)) / (z * z)


def _documented_rl_update(b, dt, horizon, tol, inputs):
    """The RLIntegral soe update of operators.py's docstring, scalar loops (as C would)."""
    from fomuav_link.fractional import build_soe

    T = build_soe(b, dt, horizon, tol)  # the table itself is checked in test_fractional_soe
    nn, L = T.n_near, T.size
    scale = dt**b
    Wa = [scale * _documented_weights(b, m)[0] for m in range(nn)]
    Wb = [scale * _documented_weights(b, m)[1] for m in range(nn)]
    z = [s * dt for s in T.rates.tolist()]
    E = [math.exp(-zl) for zl in z]
    Fa = [((w * dt) * _documented_phi(zl)[0]) * math.exp(-zl * nn) for w, zl in zip(T.weights.tolist(), z)]
    Fb = [((w * dt) * _documented_phi(zl)[1]) * math.exp(-zl * nn) for w, zl in zip(T.weights.tolist(), z)]
    bufa, bufb, H = [0.0] * (nn - 1), [0.0] * (nn - 1), [0.0] * L
    out = []
    for a, bb in inputs:
        T0 = Wa[0] * a + Wb[0] * bb
        S = 0.0
        for p in range(nn - 1):
            S = S + (Wa[p + 1] * bufa[p] + Wb[p + 1] * bufb[p])
        for l in range(L):
            S = S + H[l]
        out.append(T0 + S)
        oa, ob = bufa[nn - 2], bufb[nn - 2]
        for l in range(L):
            H[l] = E[l] * H[l] + (Fa[l] * oa + Fb[l] * ob)
        for p in range(nn - 2, 0, -1):
            bufa[p], bufb[p] = bufa[p - 1], bufb[p - 1]
        bufa[0], bufb[0] = a, bb
    return out


@pytest.mark.parametrize("b", [0.25, 0.9])
def test_soe_update_is_bit_identical_to_the_documented_equations(b):
    # the C contract: the docstrings' weights and scalar update, transcribed
    # literally with libm (Python's math), give the operator's numbers to the
    # last bit (the module avoids numpy's SIMD exp/pow on this path)
    rng = np.random.default_rng(7)
    inputs = [(float(x), float(y)) for x, y in rng.standard_normal((400, 2))]
    dt, horizon = 1e-3, 60.0
    op = RLIntegral(b, dt, (), horizon=horizon)
    ours = [float(op.step(a, bb)) for a, bb in inputs]
    ref = _documented_rl_update(b, dt, horizon, 1e-10, inputs)
    assert ours == ref


def test_operators_of_one_order_share_one_read_only_soe_table():
    """A process builds many operators of one order and step (a vehicle's plant, each law): the
    SOE table is built once, shared read-only, and two such operators still step independently."""
    from fomuav_link.fractional.operators import _soe_coefficients

    _soe_coefficients.cache_clear()
    a, b = RLIntegral(0.4, 0.01, (2, 3)), RLIntegral(0.4, 0.01, (2, 3))
    assert _soe_coefficients.cache_info().misses == 1 and _soe_coefficients.cache_info().hits == 1
    assert all(not arr.flags.writeable for arr in _soe_coefficients("trapezoid", 0.4, 0.01, 1e-10, 3600.0))
    ra = [a.push(np.full((2, 3), float(k))) for k in range(30)]
    rb = [b.push(np.full((2, 3), 1.0)) for _ in range(30)]
    fresh = RLIntegral(0.4, 0.01, (2, 3))
    assert np.array_equal(ra[-1], [fresh.push(np.full((2, 3), float(k))) for k in range(30)][-1])
    assert not np.array_equal(ra[-1], rb[-1])
