"""Distance to a convex hull against closed forms and a brute-force QP, degenerate hulls included."""

import numpy as np
import pytest
from scipy.optimize import minimize

from fomuav_link.errors import ConfigError
from fomuav_link.network import hull_dimension, hull_distance


def _qp_distance(p, v):
    """Brute force: min ||V^T w - p|| over the simplex (SLSQP from the best vertex)."""
    d0 = np.linalg.norm(v - p, axis=1)
    w0 = np.zeros(len(v))
    w0[np.argmin(d0)] = 1.0

    def f(w):
        r = w @ v - p
        return r @ r, 2.0 * (v @ r)

    res = minimize(
        f,
        w0,
        jac=True,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * len(v),
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0, "jac": lambda w: np.ones_like(w)}],
        options={"ftol": 1e-16, "maxiter": 500},
    )
    w = np.clip(res.x, 0.0, None)
    w /= w.sum()
    return min(np.linalg.norm(w @ v - p), d0.min())


def _random_hull(rng, kind):
    m = int(rng.integers(1, 9))
    if kind == "point":
        return np.repeat(rng.normal(0, 5, (1, 3)), m, axis=0)
    if kind == "segment":
        a, b = rng.normal(0, 5, (2, 3))
        return a + np.outer(rng.uniform(-1, 2, max(m, 2)), b - a)
    if kind == "plane":
        q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        uv = rng.normal(0, 5, (max(m, 3), 2))
        return rng.normal(0, 5, 3) + uv @ q[:, :2].T
    return rng.normal(0, 5, (max(m, 4), 3))


@pytest.mark.parametrize("kind", ["point", "segment", "plane", "solid"])
def test_against_brute_force(kind):
    rng = np.random.default_rng({"point": 1, "segment": 2, "plane": 3, "solid": 4}[kind])
    for _ in range(25):
        v = _random_hull(rng, kind)
        assert hull_dimension(v) == {"point": 0, "segment": 1, "plane": 2, "solid": 3}[kind]
        inside = rng.dirichlet(np.ones(len(v)), 3) @ v
        outside = rng.normal(0, 8, (4, 3))
        pts = np.vstack([inside, outside, v[:1]])
        got = hull_distance(pts, v)
        assert got.shape == (len(pts),)
        assert np.all(got[:3] <= 1e-9) and got[-1] <= 1e-9  # convex combinations and a vertex
        for p, d in zip(outside, got[3:7]):
            ref = _qp_distance(p, v)
            assert d <= ref + 1e-9  # ours is exact; the QP's point is feasible, so never closer
            assert d == pytest.approx(ref, abs=1e-6)


def test_closed_forms():
    seg = np.array([[6.0, 0.0, 2.0], [-6.0, 0.0, 2.0]])  # Example 2's hull at t = 0
    np.testing.assert_allclose(hull_distance([[0, 1, 2], [8, 0, 2], [0, 0, 5], [1, 0, 2]], seg), [1, 2, 3, 0])
    rect = np.array([[5, 1, 2], [-5, 1, 2], [5, -1, 2], [-5, -1, 2.0]])  # Example 1's, flat in z
    np.testing.assert_allclose(
        hull_distance([[0, 0, 3], [6, 2, 2], [0, 0.5, 2], [6, 2, 5]], rect), [1, 2**0.5, 0, 11**0.5]
    )
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    pts = [[0.5, 0.5, 0.5], [2, 0.5, 0.5], [2, 2, 0.5], [2, 2, 2], [0.5, 0.5, -3]]
    np.testing.assert_allclose(hull_distance(pts, cube), [0, 1, 2**0.5, 3**0.5, 3], atol=1e-15)
    np.testing.assert_allclose(hull_distance([[1, 2, 2]], [[1, 2, 4]]), [2.0])


def test_a_rectangle_collapsing_to_a_segment_is_continuous():
    """Example 1's hull at angles where sin -> 0: the distance varies continuously through the
    planar / segment switch."""
    p = np.array([[0.0, 0.3, 2.0], [6.0, 0.0, 2.0], [0.0, 0.0, 2.5]])
    prev = None
    for eps in (1e-3, 1e-8, 1e-13, 1e-16, 0.0):
        rect = np.array([[5, eps, 2], [-5, eps, 2], [5, -eps, 2], [-5, -eps, 2.0]])
        d = hull_distance(p, rect)
        np.testing.assert_allclose(d, [0.3 - eps, 1.0, 0.5], atol=1e-12)
        if prev is not None:
            assert np.all(np.abs(d - prev) <= 1e-3 + 1e-12)
        prev = d


def test_bad_input():
    with pytest.raises(ConfigError, match="vertices"):
        hull_distance([[0, 0, 0]], np.zeros((0, 3)))
    with pytest.raises(ConfigError, match="points"):
        hull_distance([[0, 0]], [[0, 0, 0]])
    with pytest.raises(ConfigError, match="finite"):
        hull_distance([[np.nan, 0, 0]], [[0, 0, 0]])
