"""GLStepper and PIStepper against Mittag-Leffler closed forms; orders; memories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from frac_reference import ml, observed_order, relax

from fomuav_link.fractional import GLStepper, PIStepper, ShortMemory


def _pi_run(a, h, T, y0, f, memory="soe"):
    s = PIStepper(a, h, y0, f, memory=memory)
    return np.array([s.step() for _ in range(int(round(T / h)))])


def _gl_run(a, h, T, y0, rhs, memory="soe"):
    s = GLStepper(a, h, y0, memory=memory)
    out = []
    for k in range(int(round(T / h))):
        out.append(s.step(rhs(k * h, s.y)))
    return np.array(out)


@pytest.mark.slow
def test_pi_relaxation_meets_the_spec_accuracy_over_sixty_seconds():
    # SPEC section 7: 1.2e-7 at h = 1e-3 over [0, 60]; the brief asks <= 1e-6
    a, h = 0.9, 1e-3
    y = _pi_run(a, h, 60.0, 1.0, lambda t, y: -y)
    err = np.max(np.abs(y - relax(np.arange(1, len(y) + 1) * h, a)))
    assert err <= 1e-6


@pytest.mark.parametrize("a", [0.3, 0.9])
def test_gl_relaxation_is_first_order(a):
    # D^a y = -y: GL is first order at fixed t > 0 (near t = 0 the t^a start of
    # the solution slows the approach for small a), so measure on [1, 4]
    errs = []
    for h in (0.02, 0.01, 0.005):
        y = _gl_run(a, h, 4.0, 1.0, lambda t, y: -y)
        t = np.arange(1, len(y) + 1) * h
        errs.append(np.max(np.abs(y - relax(t, a))[t >= 1.0]))
    for q in observed_order(errs):
        assert q == pytest.approx(1.0, abs=0.1)


def test_pi_relaxation_order_is_one_plus_a():
    # y = E_a(-t^a) ~ 1 - t^a/Gamma(1+a) is not smooth at 0: DFF's PECE error
    # is O(h^min(2, 1+a)), so 1.9 for a = 0.9 (SPEC measured ~1.9)
    a = 0.9
    errs = []
    for h in (0.02, 0.01, 0.005):
        y = _pi_run(a, h, 4.0, 1.0, lambda t, y: -y)
        errs.append(np.max(np.abs(y - relax(np.arange(1, len(y) + 1) * h, a))))
    for q in observed_order(errs):
        assert q == pytest.approx(1.0 + a, abs=0.12)


@pytest.mark.parametrize("a", [0.4, 0.8])
def test_pi_is_second_order_on_a_smooth_forcing(a):
    # D^a y = cos t, y0 = 0: f does not depend on y, so the corrector is the
    # product trapezoid on a smooth integrand: clean order 2.
    # y = I^a cos = t^a E_{2,1+a}(-t^2)
    errs = []
    for h in (0.04, 0.02, 0.01):
        y = _pi_run(a, h, 4.0, 0.0, lambda t, y: math.cos(t) + 0.0 * y)
        t = np.arange(1, len(y) + 1) * h
        errs.append(np.max(np.abs(y - t**a * ml(-(t**2), 2.0, 1.0 + a))))
    for q in observed_order(errs):
        assert q == pytest.approx(2.0, abs=0.08)


@pytest.mark.parametrize("a", [0.5, 0.9])
def test_step_response_is_one_minus_mittag_leffler(a):
    # D^a y = -y + 1, y0 = 0  ->  y = 1 - E_a(-t^a); PECE error O(h^(1+a)),
    # GL O(h), both largest near t = 0 where the solution behaves like t^a
    h = 2e-3
    y = _pi_run(a, h, 10.0, 0.0, lambda t, y: 1.0 - y)
    t = np.arange(1, len(y) + 1) * h
    exact = 1.0 - relax(t, a)
    assert np.max(np.abs(y - exact)) <= 0.5 * h**a
    assert np.max(np.abs(y - exact)[t >= 1.0]) <= 2 * h ** (1 + a)
    yg = _gl_run(a, h, 10.0, 0.0, lambda t, y: 1.0 - y)
    assert np.max(np.abs(yg - exact)[t >= 1.0]) <= 2 * h


def test_fractional_double_integrator_overshoots_like_e_2a():
    # D^a x = v, D^a v = -k x, x0 = 1, v0 = 0  ->  x = E_2a(-k t^2a)
    a, k, h, T = 0.9, 3.0, 2e-3, 10.0
    y = _pi_run(a, h, T, np.array([1.0, 0.0]), lambda t, y: np.array([y[1], -k * y[0]]))
    t = np.arange(1, len(y) + 1) * h
    x_exact = ml(-k * t ** (2 * a), 2 * a)
    assert np.max(np.abs(y[:, 0] - x_exact)) <= 5 * h ** (1 + a)
    # SPEC: 66 % overshoot below zero, from the closed form
    assert np.min(y[:, 0]) == pytest.approx(np.min(x_exact), abs=1e-5)
    assert -0.70 < np.min(y[:, 0]) < -0.62


@pytest.mark.slow
def test_soe_matches_full_memory_over_1e5_steps():
    # D^0.9 y = -y + sin t, h = 1e-3 over 100 s (1e5 steps), GL stepper (one
    # history per stepper keeps the full-memory reference affordable)
    a, h, n = 0.9, 1e-3, 100_000
    sg, fg = GLStepper(a, h, 1.0), GLStepper(a, h, 1.0, memory="full")
    ys = np.empty(n)
    yf = np.empty(n)
    for k in range(n):
        s = math.sin(k * h)
        ys[k] = sg.step(s - sg._y)
        yf[k] = fg.step(s - fg._y)
    assert np.max(np.abs(ys - yf)) <= 1e-9 * np.max(np.abs(yf))
    assert sg.n == fg.n == n


def test_pi_soe_matches_full():
    a, h, n = 0.6, 1e-2, 5000
    f = lambda t, y: -y + np.sin(t)  # noqa: E731
    ys = _pi_run(a, h, n * h, 1.0, f)
    yf = _pi_run(a, h, n * h, 1.0, f, memory="full")
    assert np.max(np.abs(ys - yf)) <= 1e-10 * np.max(np.abs(yf))


def test_short_memory_is_biased_at_every_step_size():
    # memory.py's docstring claim: a 5 s window on D^0.9 y = -y gives an error
    # that does not shrink with h, and y(60) wrong by orders of magnitude
    # (too small here: dropping old increments loses the algebraic tail)
    a = 0.9
    errs, ratios = [], []
    for h in (0.02, 0.01):
        y = _gl_run(a, h, 60.0, 1.0, lambda t, y: -y, memory=ShortMemory(window_s=5.0))
        exact = relax(np.arange(1, len(y) + 1) * h, a)
        errs.append(np.max(np.abs(y - exact)))
        ratios.append(y[-1] / exact[-1])
    assert min(errs) > 1e-2
    assert errs[1] > 0.7 * errs[0]  # halving h does not help
    assert max(ratios) < 1e-6
