"""Quadrature weights against direct numerical integrals and identities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from fomuav_link.fractional.kernels import (
    gl_weights,
    l1_weights,
    phi_const,
    phi_end,
    phi_start,
    rectangle_weights,
    trapezoid_weights,
)
from fomuav_link.fractional.soe import gl_history_weights

LAGS = [0, 1, 2, 3, 4, 5, 17, 250, 40_000, 3_000_000]


@pytest.mark.parametrize("b", [0.05, 0.3, 0.9])
def test_trapezoid_weights_match_the_interval_integrals(b):
    for m in LAGS:
        (A,), (B,) = trapezoid_weights(b, m, m + 1)
        # integrand singular at s = 0 only for m = 0: quad copes, 1e-13 asked
        ea = quad(lambda s, m=m: s ** (b - 1) * (s - m), m, m + 1, epsabs=0, epsrel=1e-13, limit=200)[0]
        eb = quad(lambda s, m=m: s ** (b - 1) * (m + 1 - s), m, m + 1, epsabs=0, epsrel=1e-13, limit=200)[0]
        assert A == pytest.approx(ea / math.gamma(b), rel=1e-12, abs=0)
        assert B == pytest.approx(eb / math.gamma(b), rel=1e-12, abs=0)


@pytest.mark.parametrize("b", [0.05, 0.5, 0.95])
def test_rectangle_is_the_sum_of_the_trapezoid_weights(b):
    A, B = trapezoid_weights(b, 0, 5000)
    R = rectangle_weights(b, 0, 5000)
    np.testing.assert_allclose(A + B, R, rtol=1e-13, atol=0)
    m = np.arange(5000, dtype=float)
    np.testing.assert_allclose(R[:50], ((m[:50] + 1) ** b - m[:50] ** b) / math.gamma(b + 1), rtol=1e-12)
    # sum of the first n rectangle weights is n**b / Gamma(b+1) (I^b of 1)
    assert np.sum(R) == pytest.approx(5000**b / math.gamma(b + 1), rel=1e-12)


def test_order_one_weights_are_the_plain_trapezoid():
    A, B = trapezoid_weights(1.0, 0, 1000)
    assert np.all(np.abs(A - 0.5) < 1e-15) and np.all(np.abs(B - 0.5) < 1e-15)


def test_l1_weights_are_rectangle_weights_of_the_complement():
    np.testing.assert_array_equal(l1_weights(0.3, 0, 100), rectangle_weights(0.7, 0, 100))


@pytest.mark.parametrize("a", [0.2, 0.9])
def test_gl_weights_partial_sums_are_the_history_weights(a):
    w = gl_weights(a, 2000)
    assert w[0] == 1.0 and w[1] == pytest.approx(-a, rel=1e-15)
    np.testing.assert_allclose(np.cumsum(w), gl_history_weights(1 - a, np.arange(2000)), rtol=1e-11)


@pytest.mark.parametrize("z", [0.0, 1e-14, 1e-6, 0.2, 0.9999, 1.0, 1.0001, 2.5, 40.0])
def test_mode_interval_integrals(z):
    es = quad(lambda r: math.exp(-z * r) * r, 0, 1, epsabs=0, epsrel=1e-13)[0]
    ee = quad(lambda r: math.exp(-z * r) * (1 - r), 0, 1, epsabs=0, epsrel=1e-13)[0]
    assert phi_start(np.array(z)) == pytest.approx(es, rel=2e-15)
    assert phi_end(np.array(z)) == pytest.approx(ee, rel=2e-15)
    assert phi_const(np.array(z)) == pytest.approx(es + ee, rel=2e-15)


def test_gamma_is_the_c_librarys_tgamma_not_cpythons():
    from frac_reference import c_tgamma

    from fomuav_link.fractional import _libm

    assert "fallback" not in _libm.tgamma_source()
    xs = np.linspace(0.05, 4.0, 400)
    ours = [_libm.tgamma(x) for x in xs]
    assert ours == [c_tgamma(x) for x in xs]  # bit for bit what C's tgamma returns
    np.testing.assert_allclose(ours, [math.gamma(x) for x in xs], rtol=1e-15, atol=0)
    # and the two differ in the last bit often enough that the choice matters
    assert sum(a != math.gamma(x) for a, x in zip(ours, xs)) > 40
    # the weights use it: B_0 = 1/Gamma(b+2)
    assert trapezoid_weights(0.9, 0, 1)[1][0] == 1.0 / c_tgamma(2.9)


def test_gamma_falls_back_to_math_gamma_without_libm(monkeypatch):
    import ctypes.util

    from fomuav_link.fractional import _libm

    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    _libm._load.cache_clear()
    try:
        assert "fallback" in _libm.tgamma_source()
        assert _libm.tgamma(2.9) == math.gamma(2.9)
    finally:
        monkeypatch.undo()
        _libm._load.cache_clear()
    assert "fallback" not in _libm.tgamma_source()
