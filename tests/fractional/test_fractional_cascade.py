"""The fast paths keep the documented summation order: sequential_rows against scalar loops, the
SOE update for vector samples against a scalar transcription, RLCascade against two RLIntegrals."""

from __future__ import annotations

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.fractional import RLCascade, RLIntegral, ShortMemory
from fomuav_link.fractional.memory import sequential_rows


@pytest.mark.parametrize("P", [1, 2, 3, 6, 30, 60, 301, 5000])
@pytest.mark.parametrize("K", [1, 2, 9, 56, 200])
def test_sequential_rows_adds_the_rows_in_order(K, P):
    rng = np.random.default_rng(K * 1000 + P)
    # magnitudes spread over 40 decades: any other order of the additions changes the bits
    terms = rng.standard_normal((K, P)) * np.exp(rng.uniform(-45.0, 45.0, (K, P)))
    ref = terms[0].copy()
    for k in range(1, K):
        for e in range(P):  # scalar, as the C code
            ref[e] = ref[e] + terms[k, e]
    out = np.empty(P)
    assert sequential_rows(terms, out) is out
    assert out.tobytes() == ref.tobytes()
    if K >= 56 and P >= 30:  # the check can fail: numpy's pairwise sum is another order
        assert not np.array_equal(np.add.reduce(np.ascontiguousarray(terms.T), axis=-1), ref)


def _scalar_soe_rl(b, dt, horizon, inputs):
    """The soe update of operators.py's docstring, one scalar component at a time (as C).
    Weights and table from the library (their own bit-identity tests are in test_fractional_soe
    and test_fractional_operators); this checks the update order for vector samples."""
    from fomuav_link.fractional.operators import make_rl_history

    hist, w0 = make_rl_history("trapezoid", b, dt, (), "soe", 1e-10, horizon)
    Wa = [w0[0]] + hist._Wn[:, 0, 0].tolist()
    Wb = [w0[1]] + hist._Wn[:, 1, 0].tolist()
    E = hist._E[:, 0].tolist()
    Fa, Fb = hist._F[0, :, 0].tolist(), hist._F[1, :, 0].tolist()
    nn, L = len(Wa), len(E)
    n_el = inputs.shape[2]
    out = np.empty(inputs.shape[:1] + (n_el,))
    for e in range(n_el):
        bufa, bufb, H = [0.0] * (nn - 1), [0.0] * (nn - 1), [0.0] * L
        for j, (a, bb) in enumerate(inputs[:, :, e].tolist()):
            T0 = Wa[0] * a + Wb[0] * bb
            S = Wa[1] * bufa[0] + Wb[1] * bufb[0]
            for p in range(1, nn - 1):
                S = S + (Wa[p + 1] * bufa[p] + Wb[p + 1] * bufb[p])
            for l in range(L):
                S = S + H[l]
            out[j, e] = T0 + S
            oa, ob = bufa[nn - 2], bufb[nn - 2]
            for l in range(L):
                H[l] = E[l] * H[l] + (Fa[l] * oa + Fb[l] * ob)
            bufa = [a] + bufa[:-1]
            bufb = [bb] + bufb[:-1]
    return out


def test_soe_update_for_vector_samples_is_the_scalar_update():
    rng = np.random.default_rng(3)
    steps, shape = 250, (4, 3)
    inputs = rng.standard_normal((steps, 2, 12)) * np.exp(rng.uniform(-5, 5, (steps, 2, 12)))
    op = RLIntegral(0.9, 1e-3, shape, horizon=10.0)
    ours = np.array([op.step(a.reshape(shape), b.reshape(shape)).reshape(-1) for a, b in inputs])
    assert ours.tobytes() == _scalar_soe_rl(0.9, 1e-3, 10.0, inputs).tobytes()


MEMORIES = ["soe", "full", ShortMemory(0.004), ShortMemory(0.0005)]


def _pair_run(order, memory, shape, blocks, rng, cascade=None):
    """Two RLIntegrals stepped as the plant's docstring says, and an RLCascade, on the same f."""
    y0, z0 = rng.standard_normal(shape), rng.standard_normal(shape)
    kw = dict(memory=memory, horizon=5.0)
    iy, iz = RLIntegral(order, 1e-3, shape, **kw), RLIntegral(order, 1e-3, shape, **kw)
    c = cascade or RLCascade(order, 1e-3, y0, z0, **kw)
    y, z = y0.copy(), z0.copy()
    for S in blocks:
        f = rng.standard_normal((S + 1,) + shape)
        for i in range(S):
            y_new = y0 + iy.step(f[i], f[i + 1])
            z = z0 + iz.step(y, y_new)
            y = y_new
        yc, zc = c.advance(f)
        assert yc.tobytes() == y.tobytes() and zc.tobytes() == z.tobytes()
    return iy, iz, c, y, z


@pytest.mark.parametrize("memory", MEMORIES, ids=["soe", "full", "short4", "short1"])
@pytest.mark.parametrize("order", [0.9, 0.3, 1.0])
def test_cascade_is_bit_identical_to_two_rl_integrals(order, memory):
    rng = np.random.default_rng(8)
    # 1, 3 and 10 steps a call, and 100 (more than the spare slots of the SOE buffer)
    blocks = [1, 3, 10] * 8 + [100, 10, 1] + [10] * 10
    iy, iz, c, y, z = _pair_run(order, memory, (4, 3), blocks, rng)
    sy, sz = c.integral_states()
    for ours, theirs in ((sy, iy.get_state()), (sz, iz.get_state())):
        assert ours.keys() == theirs.keys()
        assert ours["n"] == theirs["n"] and ours["last"].tobytes() == theirs["last"].tobytes()
        assert ours["sum"].tobytes() == theirs["sum"].tobytes()
        if theirs["history"] is None:
            assert ours["history"] is None
        else:
            assert ours["history"].keys() == theirs["history"].keys()
            for key, value in theirs["history"].items():
                assert np.asarray(ours["history"][key]).tobytes() == np.asarray(value).tobytes(), key
    assert np.array_equal(c.y, y) and np.array_equal(c.z, z)


@pytest.mark.parametrize("memory", ["soe", "full"])
def test_cascade_continues_from_rl_integral_states(memory):
    rng = np.random.default_rng(4)
    shape = (2, 3)
    iy, iz, c, y, z = _pair_run(0.8, memory, shape, [10] * 9, rng)
    fresh = RLCascade(0.8, 1e-3, c.y0, c.z0, memory=memory, horizon=5.0)
    fresh.set_integral_states(iy.get_state(), iz.get_state(), y, z)
    f = rng.standard_normal((31,) + shape)
    a, b = c.advance(f), fresh.advance(f)
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    assert fresh.n == c.n == 120


def test_cascade_rejects_bad_input():
    c = RLCascade(0.9, 1e-3, np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="f must have shape"):
        c.advance(np.zeros((1, 3)))
    with pytest.raises(ConfigError, match="f must have shape"):
        c.advance(np.zeros((4, 2)))
    with pytest.raises(ConfigError, match="z0 has shape"):
        RLCascade(0.9, 1e-3, np.zeros(3), np.zeros(2))
    with pytest.raises(ConfigError, match="order"):
        RLCascade(1.5, 1e-3, np.zeros(3), np.zeros(3))
    sy, sz = c.integral_states()
    with pytest.raises(ConfigError, match="different numbers of steps"):
        c.set_integral_states(sy, dict(sz, n=3), np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="does not fit"):
        bad = dict(sy, history=dict(sy["history"], buf=np.zeros((2, 3, 4))))
        c.set_integral_states(bad, sz, np.zeros(3), np.zeros(3))
