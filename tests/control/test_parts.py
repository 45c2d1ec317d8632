"""Parts of the controllers against closed forms: RBF basis, surface, adaptive laws, leaders."""

import math

import numpy as np
import pytest
from pymittagleffler import mittag_leffler

from fomuav_link.control import FractionalAdaptiveLaw, Leader, RBFBasis, SlidingSurface, halton_centres, sig, switch
from fomuav_link.errors import ConfigError
from fomuav_link.scenario import TrajectorySpec

ALPHA = 0.9


def test_halton_centres_are_deterministic_spread_and_nested():
    c9 = halton_centres(9)
    assert c9.shape == (9, 6)
    assert np.all(c9[0] == 0.0)  # the origin first
    assert np.all(np.abs(c9) < 1.0)
    assert np.array_equal(halton_centres(20)[:9], c9)  # a prefix of the larger set
    # the first Halton point is (1/2, 1/3, 1/5, 1/7, 1/11, 1/13) mapped to [-1, 1]
    assert np.allclose(c9[1], [2 / p - 1 for p in (2, 3, 5, 7, 11, 13)], rtol=0, atol=1e-15)
    assert len({tuple(r) for r in c9}) == 9  # distinct
    with pytest.raises(ConfigError, match="count"):
        halton_centres(0)


def test_rbf_values_and_combination_match_the_formula():
    basis = RBFBasis(centres=5, width=0.7, span=2.0)
    rng = np.random.default_rng(1)
    e, ev = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    phi = basis(e, ev)
    z = np.hstack([e, ev]) / 2.0
    for i in range(4):
        for c in range(5):
            ref = math.exp(-sum((z[i, d] - basis.centres[c, d]) ** 2 for d in range(6)) / 0.49)
            assert phi[i, c] == pytest.approx(ref, rel=1e-13)
    assert basis(np.zeros((1, 3)), np.zeros((1, 3)))[0, 0] == 1.0  # centre 0 at the origin
    wt = rng.normal(size=(4, 3, 5))  # transposed weights (n, 3, C)
    nn = RBFBasis.combine(wt, phi)
    assert np.allclose(nn, np.einsum("njc,nc->nj", wt, phi), rtol=1e-13)
    assert np.array_equal(RBFBasis.outer(e, phi), e[:, :, None] * phi[:, None, :])


def test_sig_and_switching():
    e = np.array([[-4.0, 0.0, 0.25]])
    assert np.allclose(sig(e, 0.5), [[-2.0, 0.0, 0.5]])
    assert np.array_equal(switch(e, "sign", 0.1), [[-1.0, 0.0, 1.0]])
    assert np.allclose(switch(np.array([[-4.0, 0.02, 0.25]]), "boundary", 0.1), [[-1.0, 0.2, 1.0]])
    with pytest.raises(ConfigError, match="switching"):
        switch(e, "tanh", 0.1)


@pytest.mark.parametrize("with_velocity", [True, False])
def test_surface_integrates_a_linear_error_exactly(with_velocity):
    # e(t) = c0 + c1 t  =>  I^(1-a) e = c0 t^(1-a)/G(2-a) + c1 t^(2-a)/G(3-a) (trapezoid exact on linear e)
    dt, n = 0.01, 2
    surf = SlidingSurface(ALPHA, dt, n, 2.0, 1.6, 0.6, with_velocity=with_velocity, memory="soe", horizon=10.0)
    c0, c1 = np.array([[0.5, -1.0, 2.0], [0.1, 0.2, -0.3]]), np.array([[0.3, 0.0, -0.2], [1.0, -1.0, 0.5]])
    ev = np.full((n, 3), 0.7)
    b = 1.0 - ALPHA
    for k in range(400):
        t = k * dt
        e = c0 + c1 * t
        s = surf.step(e, ev)
    ie = c0 * t**b / math.gamma(1 + b) + c1 * t ** (1 + b) / math.gamma(2 + b)
    ref = ie + 2.0 * e + 1.6 * np.sign(e) * np.abs(e) ** 0.6 + (ev if with_velocity else 0.0)
    assert np.allclose(s, ref, rtol=0, atol=1e-8)


def test_adaptive_law_with_a_constant_rate_is_exact():
    # D^a y = r (r held) => y = y0 + r t^a / Gamma(1 + a)
    dt = 0.01
    law = FractionalAdaptiveLaw(ALPHA, dt, np.array([1.7, 2.0]), memory="soe", horizon=10.0)
    r = np.array([0.3, -0.2])
    for _ in range(500):
        y = law.step(r)
    t = 500 * dt
    assert np.allclose(y, [1.7, 2.0] + r * t**ALPHA / math.gamma(1 + ALPHA), rtol=0, atol=1e-9)
    law.reset()
    assert np.array_equal(law.value, [1.7, 2.0])


def test_projection_holds_the_estimate_in_its_box():
    dt = 0.01
    law = FractionalAdaptiveLaw(ALPHA, dt, np.array([1.0, 1.0]), lower=0.5, upper=1.5, memory="full")
    ys = [law.step(np.array([5.0, -5.0])).copy() for _ in range(200)]
    ys = np.array(ys)
    assert np.all(ys[:, 0] <= 1.5) and np.all(ys[:, 1] >= 0.5)
    assert ys[-1, 0] == 1.5 and ys[-1, 1] == 0.5  # reached and held
    # an inward rate moves it off the bound at once
    y = law.step(np.array([-5.0, 5.0]))
    assert y[0] < 1.5 and y[1] > 0.5
    with pytest.raises(ConfigError, match="both bounds"):
        FractionalAdaptiveLaw(ALPHA, dt, np.zeros(1), lower=0.0)


def _caputo_circle(traj: TrajectorySpec, t: float, a: float) -> np.ndarray:
    """D^a of (r cos(w t + p), r sin(w t + p), h) from the Mittag-Leffler closed forms."""
    w, r, p = traj.omega, traj.radius, traj.phase
    z = -(w * w) * t * t
    dcos = -(w * w) * t ** (2 - a) * mittag_leffler(z, 2.0, 3.0 - a).real
    dsin = w * t ** (1 - a) * mittag_leffler(z, 2.0, 2.0 - a).real
    # cos(wt + p) = cos p cos wt - sin p sin wt; sin(wt + p) = sin p cos wt + cos p sin wt
    return np.array([r * (math.cos(p) * dcos - math.sin(p) * dsin), r * (math.sin(p) * dcos + math.cos(p) * dsin), 0.0])


def test_leader_velocity_is_the_caputo_derivative_of_its_path():
    traj = TrajectorySpec(kind="circle", radius=6.0, omega=0.15, phase=math.pi / 3, height=2.0)
    errs = []
    for dt in (0.02, 0.01):
        leader = Leader(traj, ALPHA, dt, memory="soe", horizon=30.0)
        worst = 0.0
        for k in range(int(round(20.0 / dt)) + 1):
            st = leader.step(k)
            if k and k % int(round(1.0 / dt)) == 0:
                worst = max(worst, float(np.max(np.abs(st.v_alpha - _caputo_circle(traj, k * dt, ALPHA)))))
        errs.append(worst)
        assert np.allclose(st.x, [6 * math.cos(0.15 * 20 + math.pi / 3), 6 * math.sin(0.15 * 20 + math.pi / 3), 2.0])
    # L1 is O(dt^(2-a)) = O(dt^1.1); the velocity is ~0.9 m/s^a
    assert errs[1] < 2e-3
    assert 1.8 < errs[0] / errs[1] < 2.6


def test_leader_polyline_and_order_of_steps():
    traj = TrajectorySpec(kind="polyline", waypoints=((0.0, 0.0, 0.0, 2.0), (1.0, 1.0, -1.0, 2.0)))
    leader = Leader(traj, ALPHA, 0.25)
    xs = [leader.step(k).x for k in range(7)]
    assert np.allclose(xs[2], [0.5, -0.5, 2.0]) and np.allclose(xs[6], [1.0, -1.0, 2.0])
    assert np.array_equal(leader.step(6).x, xs[6])  # repeating the last step is allowed
    with pytest.raises(ConfigError, match="in order"):
        leader.step(9)
    state = leader.get_state()
    a = leader.step(7)
    leader.set_state(state)
    assert np.array_equal(leader.step(7).v_alpha, a.v_alpha)
