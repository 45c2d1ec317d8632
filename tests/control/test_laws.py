"""The three laws: the printed formula at step 0, shape-independent arithmetic, state round trips."""

import numpy as np
import pytest

from fomuav_link.control import BASELINE, FTAG, PUBLISHED, make_controller
from fomuav_link.errors import ConfigError, UsageError
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict


def _scenario(kind, switching="sign"):
    return apply_overrides(load_scenario("example2"), controller=kind, switching=switching, duration=5.0)


def _inputs(n, steps, seed=0):
    """Smooth random error histories (steps, n, 3) around the scales of a run."""
    rng = np.random.default_rng(seed)
    e = np.cumsum(rng.normal(scale=0.05, size=(steps, n, 3)), axis=0) + rng.normal(size=(1, n, 3))
    ev = np.cumsum(rng.normal(scale=0.05, size=(steps, n, 3)), axis=0)
    x = rng.normal(size=(steps, n, 3))
    return e, ev, x, 0.1 * x


@pytest.mark.parametrize("kind", ["ftag", "published", "baseline"])
def test_make_controller_picks_the_variant(kind):
    ctrl = make_controller(_scenario(kind), 3)
    assert ctrl.variant is {"ftag": FTAG, "published": PUBLISHED, "baseline": BASELINE}[kind]
    assert ctrl.leader_sign == (-1 if kind == "published" else 1)
    with pytest.raises(ConfigError, match="n:"):
        make_controller(_scenario(kind), 0)


@pytest.mark.parametrize("kind", ["ftag", "published", "baseline"])
def test_step_zero_is_the_printed_formula(kind):
    sc = _scenario(kind)
    c = sc.controller
    ctrl = make_controller(sc, 2)
    e = np.array([[0.4, -0.2, -1.0], [0.0, 0.3, 0.5]])
    ev = np.array([[0.1, 0.1, -0.2], [-0.3, 0.0, 0.2]])
    out = ctrl.step(0, e, ev, np.zeros((2, 3)), np.zeros((2, 3)))
    s = c.lambda1 * e + c.lambda2 * np.sign(e) * np.abs(e) ** c.rho + (0.0 if kind == "published" else ev)
    u = -c.m_hat0 * (c.k1 * s + c.k2 * np.sign(s))  # I^(1-a) e = 0 and W = 0 at t = 0
    u[:, 2] += c.m_hat0 * sc.model.g
    assert np.allclose(out.s, s, rtol=1e-15) and np.allclose(out.u_c, u, rtol=1e-15)
    assert np.array_equal(out.m_hat, [c.m_hat0] * 2) and np.array_equal(out.nn, np.zeros((2, 3)))
    with pytest.raises(UsageError, match="in order"):
        ctrl.step(5, e, ev, e, e)


def test_adaptive_laws_move_in_the_derived_directions():
    # a vehicle too low (e_z < 0) must raise ftag's mass estimate; published lowers it
    for kind, sign in (("ftag", +1), ("published", -1), ("baseline", 0)):
        ctrl = make_controller(_scenario(kind), 1)
        e = np.array([[0.0, 0.0, -0.5]])
        for k in range(50):
            out = ctrl.step(k, e, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
        assert np.sign(out.m_hat[0] - 1.7) == sign
        if kind == "ftag":  # D^a W = +gamma Phi s^T: W^T Phi grows along s, so -W^T Phi opposes s
            assert out.nn[0, 2] < 0 and out.s[0, 2] < 0


@pytest.mark.parametrize(
    "kind, switching", [("ftag", "sign"), ("ftag", "boundary"), ("published", "sign"), ("baseline", "boundary")]
)
def test_a_follower_alone_equals_the_same_follower_in_a_batch(kind, switching):
    sc = _scenario(kind, switching)
    n, steps = 10, 150
    e, ev, x, v = _inputs(n, steps)
    batch = make_controller(sc, n)
    alone = [make_controller(sc, 1) for _ in range(n)]
    for k in range(steps):
        ob = batch.step(k, e[k], ev[k], x[k], v[k])
        for i in range(n):
            oi = alone[i].step(k, e[k, i : i + 1], ev[k, i : i + 1], x[k, i : i + 1], v[k, i : i + 1])
            for name in ("u_c", "s", "m_hat", "nn"):
                a, b = getattr(ob, name)[i], getattr(oi, name)[0]
                assert np.array_equal(a, b), f"{name} of follower {i} differs at step {k}: {a} vs {b}"


def test_state_round_trip_continues_bit_identically():
    sc = _scenario("ftag")
    e, ev, x, v = _inputs(3, 120, seed=4)
    a, b = make_controller(sc, 3), make_controller(sc, 3)
    for k in range(60):
        a.step(k, e[k], ev[k], x[k], v[k])
    b.set_state(a.get_state())
    for k in range(60, 120):
        oa, ob = a.step(k, e[k], ev[k], x[k], v[k]), b.step(k, e[k], ev[k], x[k], v[k])
        assert np.array_equal(oa.u_c, ob.u_c) and np.array_equal(oa.m_hat, ob.m_hat)
    a.reset()
    assert a.step(0, e[0], ev[0], x[0], v[0]).m_hat[0] == sc.controller.m_hat0


def test_nn_can_be_switched_off_in_the_scenario():
    d = scenario_to_dict(_scenario("ftag"))
    d["controller"]["nn"]["enabled"] = False
    ctrl = make_controller(parse_scenario(d), 2)
    e, ev, x, v = _inputs(2, 20)
    for k in range(20):
        out = ctrl.step(k, e[k], ev[k], x[k], v[k])
    assert ctrl.w_hat is None and np.array_equal(out.nn, np.zeros((2, 3)))
