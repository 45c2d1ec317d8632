"""Delayed histories: the interpolation formula, exact samples, edge cases, ring = per-neighbour."""

import numpy as np
import pytest

from fomuav_link.errors import ConfigError, UsageError
from fomuav_link.network import DelayedHistory, HistoryRing, interpolate, query_time


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def test_interpolate_is_exact_at_both_ends():
    rng = np.random.default_rng(0)
    for _ in range(200):
        xa = rng.normal(0, 10.0 ** rng.integers(-3, 17), 3)
        xb = rng.normal(0, 10.0 ** rng.integers(-3, 17), 3)
        ta = rng.uniform(-5, 5)
        tb = ta + rng.uniform(1e-6, 1.0)
        assert _bits(interpolate(ta, ta, xa, tb, xb)) == _bits(xa)
        assert _bits(interpolate(tb, ta, xa, tb, xb)) == _bits(xb)
        tq = ta + 0.3 * (tb - ta)
        assert _bits(interpolate(tq, ta, xa, tb, xb)) == _bits(xa + (xb - xa) * ((tq - ta) / (tb - ta)))
    # the plain formula is not exact at t_b when magnitudes differ: the special case matters
    xa, xb = np.array([1e17, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    assert (xa + (xb - xa) * 1.0)[0] != 1.0 and interpolate(2.0, 1.0, xa, 2.0, xb)[0] == 1.0


def test_interpolate_vectorised_equals_row_by_row():
    rng = np.random.default_rng(1)
    ta, tb = rng.uniform(0, 1, 50), rng.uniform(1, 2, 50)
    tq = np.where(rng.random(50) < 0.3, ta, np.where(rng.random(50) < 0.3, tb, rng.uniform(0, 2, 50)))
    xa, xb = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    many = interpolate(tq, ta, xa, tb, xb)
    for r in range(50):
        assert _bits(many[r]) == _bits(interpolate(float(tq[r]), float(ta[r]), xa[r], float(tb[r]), xb[r]))


def test_query_time_is_exact_for_whole_step_delays():
    for k in range(0, 6001, 7):
        assert query_time(k, 0.01, 0.08) == (k - 8) * 0.01
    assert query_time(100, 0.01, 0.085) == 100 * 0.01 - 0.085
    assert query_time(5, 0.01, 0.0) == 5 * 0.01


def _filled(dt=0.01, steps=40, capacity=0.2, seed=2):
    rng = np.random.default_rng(seed)
    xs, vs = rng.normal(size=(steps, 3)), rng.normal(size=(steps, 3))
    hist = DelayedHistory(dt, capacity)
    for k in range(steps):
        assert hist.add(k, xs[k], vs[k])
    return hist, xs, vs


def test_delayed_history_samples_interpolation_and_edges():
    dt = 0.01
    hist, xs, vs = _filled(dt)
    assert hist.newest_step == 39
    for k in range(30, 40):  # integer delays return the stored sample exactly
        x, v = hist.at(query_time(k, dt, 0.08))
        assert _bits(x) == _bits(xs[k - 8]) and _bits(v) == _bits(vs[k - 8])
    t = 35 * dt - 0.085
    x, v = hist.at(t)
    ka = 26  # 0.35 - 0.085 = 0.265 s
    assert _bits(x) == _bits(interpolate(t, ka * dt, xs[ka], (ka + 1) * dt, xs[ka + 1]))
    assert _bits(v) == _bits(interpolate(t, ka * dt, vs[ka], (ka + 1) * dt, vs[ka + 1]))
    with pytest.raises(UsageError, match="beyond the newest sample"):
        hist.at(39 * dt + 1e-9)
    assert hist.ready(39 * dt) and not hist.ready(40 * dt)
    with pytest.raises(UsageError, match="older than"):
        hist.at(5 * dt)
    first, _, _ = _filled(dt, steps=5)
    x, v = first.at(-0.08)  # before the first sample: the first sample
    assert _bits(x) == _bits(_filled(dt, steps=5)[1][0])


def test_duplicates_out_of_order_and_gaps_are_counted_and_handled():
    dt = 0.01
    hist = DelayedHistory(dt, 1.0)
    x = np.arange(3.0)
    assert hist.add(0, x, x) and hist.add(1, x + 1, x + 1)
    assert not hist.add(1, x + 9, x + 9)  # duplicate: the first one stays
    assert not hist.add(0, x + 9, x + 9)  # out of order
    assert hist.add(4, x + 4, -x)  # steps 2, 3 lost
    assert (hist.duplicates, hist.out_of_order, hist.missing) == (1, 1, 2)
    assert _bits(hist.at(1 * dt)[0]) == _bits(x + 1)
    t = 2.5 * dt  # across the gap: interpolate between the held stamps 1 and 4
    assert _bits(hist.at(t)[0]) == _bits(interpolate(t, 1 * dt, x + 1, 4 * dt, x + 4))
    assert _bits(hist.at(4 * dt)[1]) == _bits(-x)
    with pytest.raises(ConfigError, match="shape"):
        hist.add(5, np.zeros(2), np.zeros(3))


def test_ring_buffer_is_bit_identical_to_delayed_history():
    dt, n, steps, cap = 0.01, 6, 120, 0.15
    rng = np.random.default_rng(5)
    ring = HistoryRing(dt, cap, n)
    hists = [DelayedHistory(dt, cap) for _ in range(n)]
    delays = [0.0, 0.01, 0.08, 0.085, 0.123, 0.15]
    checked = 0
    for k in range(steps):
        x = rng.normal(0, 10, (n, 3)) * 10.0 ** rng.integers(-3, 4, (n, 1))
        v = rng.normal(size=(n, 3))
        ring.add(k, x, v)
        for i in range(n):
            hists[i].add(k, x[i], v[i])
        agents = rng.integers(0, n, 12)
        ts = np.array([query_time(k, dt, delays[j % len(delays)]) for j in range(12)])
        rx, rv = ring.at(agents, ts)
        for r, (a, t) in enumerate(zip(agents, ts)):
            hx, hv = hists[a].at(float(t))
            assert _bits(rx[r]) == _bits(hx) and _bits(rv[r]) == _bits(hv), (k, a, t)
            checked += 1
    assert checked == steps * 12
    with pytest.raises(UsageError, match="beyond the newest"):
        ring.at([0], [steps * dt])
    with pytest.raises(UsageError, match="older than"):
        ring.at([0], [(steps - 30) * dt])
    with pytest.raises(UsageError, match="consecutive"):
        ring.add(steps + 1, np.zeros((n, 3)), np.zeros((n, 3)))


def test_ring_at_whole_steps_equals_the_interpolating_query_bit_for_bit():
    """The simulator's fast query (every delay a whole number of steps) returns what ``at`` does
    at those times, to the bit: before the first sample, on the newest, with signed zeros, and
    with its errors for steps the ring does not hold."""
    dt, n = 0.01, 4
    rng = np.random.default_rng(7)
    ring = HistoryRing(dt, 0.2, n)
    for k in range(3, 60):
        x = rng.normal(size=(n, 3))
        x[0, 0] = -0.0
        ring.add(k, x, rng.normal(size=(n, 3)))
        agents = np.array([0, 1, 2, 3, 0, 2])
        lags = np.array([0, 1, 2, 5, 7, 20])
        steps = np.minimum(k - lags + np.array([0, 0, 0, 0, -100, 0]), k)
        steps = np.maximum(steps, k - 19)
        got = ring.at_steps(agents, steps)
        want = ring.at(agents, np.array([query_time(k, dt, lag * dt) for lag in k - steps]))
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want)), k
    with pytest.raises(UsageError, match="beyond the newest"):
        ring.at_steps([0], [60])
    with pytest.raises(UsageError, match="older than the ring holds"):
        ring.at_steps([0], [20])
