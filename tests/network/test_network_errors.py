"""Containment errors: the formula, its zero at the target, alone = batch = slot table."""

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.network import (
    DelayedHistory,
    HistoryRing,
    Topology,
    build_slot_table,
    containment_errors,
    query_time,
    slot_containment_errors,
    slot_states,
)
from fomuav_link.scenario import load_scenario


def test_formula_and_leader_sign():
    xi, vi = np.array([[1.0, 2.0, 3.0]]), np.array([[0.5, 0.0, -1.0]])
    xj, vj = np.array([[0.0, 1.0, 1.0]]), np.array([[0.0, 0.0, 0.0]])
    xk, vk = np.array([[4.0, 0.0, 2.0]]), np.array([[1.0, 1.0, 1.0]])
    samples = [(2.0, False, xj, vj), (0.5, True, xk, vk)]
    e, ev = containment_errors(xi, vi, samples)
    np.testing.assert_array_equal(e, 2.0 * (xi - xj) + 0.5 * (xi - xk))
    np.testing.assert_array_equal(ev, 2.0 * (vi - vj) + 0.5 * (vi - vk))
    e_pub, ev_pub = containment_errors(xi, vi, samples, leader_sign=-1.0)
    np.testing.assert_array_equal(e_pub, 2.0 * (xi - xj) - 0.5 * (xi - xk))
    np.testing.assert_array_equal(ev_pub, 2.0 * (vi - vj) - 0.5 * (vi - vk))
    with pytest.raises(ConfigError, match="x_i, v_i"):
        containment_errors(np.zeros(3), np.zeros(3), samples)


def test_errors_vanish_at_the_containment_target_only_with_the_corrected_sign():
    sc = load_scenario("example2")
    topo = Topology.from_scenario(sc)
    table = build_slot_table(topo)
    xl = np.array([[6.0 * np.cos(0.7), 6.0 * np.sin(0.7), 2.0], [-6.0 * np.cos(0.7), -6.0 * np.sin(0.7), 2.0]])
    xf = topo.target(xl)
    everyone = np.vstack([xf, xl])  # rows = global ids
    x_nb = everyone[table.sender]
    e, _ = slot_containment_errors(xf, np.zeros_like(xf), x_nb, np.zeros_like(x_nb), table)
    assert np.abs(e).max() < 1e-12
    e_pub, _ = slot_containment_errors(xf, np.zeros_like(xf), x_nb, np.zeros_like(x_nb), table, leader_sign=-1.0)
    assert np.abs(e_pub).max() > 1.0


def test_one_follower_alone_batch_and_slot_table_agree_bit_for_bit():
    sc = load_scenario("example1")  # in-degrees 1..3: the table pads
    topo = Topology.from_scenario(sc)
    table = build_slot_table(topo)
    assert table.width == 3 and not table.valid.all()
    rng = np.random.default_rng(11)
    n_all = topo.nf + topo.nl
    for _ in range(20):
        scale = 10.0 ** rng.integers(-6, 3)
        xs, vs = rng.normal(0, scale, (n_all, 3)), rng.normal(0, scale, (n_all, 3))
        x_nb, v_nb = xs[table.sender], vs[table.sender]
        x_nb[~table.valid] = np.nan  # padding never leaks into real slots
        e, ev = slot_containment_errors(xs[: topo.nf], vs[: topo.nf], x_nb, v_nb, table)
        assert np.all(np.isfinite(e)) and np.all(np.isfinite(ev))
        for r, fid in enumerate(topo.follower_ids):
            samples = [
                (ln.weight, ln.is_leader, xs[ln.sender][None], vs[ln.sender][None]) for ln in topo.neighbours(fid)
            ]
            ea, eva = containment_errors(xs[fid][None], vs[fid][None], samples)
            assert ea.tobytes() == e[r : r + 1].tobytes() and eva.tobytes() == ev[r : r + 1].tobytes()
    # a batch with per-row weights over followers sharing one neighbour-slot layout
    w = rng.uniform(0.1, 3.0, 4)
    xi, xj = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    e_batch, _ = containment_errors(xi, xi, [(w, False, xj, xj), (w[::-1], True, xi * 0.5, xi)])
    for r in range(4):
        e_one, _ = containment_errors(
            xi[r : r + 1],
            xi[r : r + 1],
            [(w[r], False, xj[r : r + 1], xj[r : r + 1]), (w[3 - r], True, xi[r : r + 1] * 0.5, xi[r : r + 1])],
        )
        assert e_one.tobytes() == e_batch[r : r + 1].tobytes()


def test_slot_states_from_the_ring_equal_per_neighbour_histories():
    sc = load_scenario("example2")
    topo = Topology.from_scenario(sc)
    table = build_slot_table(topo)
    dt, n_all = 0.01, topo.nf + topo.nl
    ring = HistoryRing(dt, topo.max_delay + dt, n_all)
    hists = {i: DelayedHistory(dt, topo.max_delay + dt) for i in range(n_all)}
    rng = np.random.default_rng(4)
    for k in range(30):
        x, v = rng.normal(size=(n_all, 3)), rng.normal(size=(n_all, 3))
        ring.add(k, x, v)
        for i in range(n_all):
            hists[i].add(k, x[i], v[i])
        x_nb, v_nb = slot_states(ring, table, k)
        for r, fid in enumerate(topo.follower_ids):
            for s, ln in enumerate(topo.neighbours(fid)):
                hx, hv = hists[ln.sender].at(query_time(k, dt, ln.delay_s))
                assert hx.tobytes() == x_nb[r, s].tobytes() and hv.tobytes() == v_nb[r, s].tobytes()
