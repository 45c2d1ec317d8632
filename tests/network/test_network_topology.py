"""Topology: matrices, the containment target inside the leaders' hull, Assumption 4.1."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fomuav_link.errors import ConfigError, TopologyError
from fomuav_link.network import Link, Topology, hull_distance
from fomuav_link.scenario import load_scenario, parse_scenario, scenario_to_dict


def test_example2_matrices_follow_the_scenario_links():
    sc = load_scenario("example2")
    topo = Topology.from_scenario(sc)
    assert topo.follower_ids == tuple(range(10)) and topo.leader_ids == (10, 11)
    assert topo.A.shape == (10, 10) and topo.B.shape == (10, 2)
    assert topo.A[0, 1] == 1.0 and topo.A[1, 0] == 1.0 and topo.A[0, 2] == 0.0
    assert topo.B[0, 0] == 1.0 and topo.B[4, 1] == 1.0 and topo.B[9, 1] == 1.0 and topo.B[1].sum() == 0.0
    np.testing.assert_array_equal(topo.L1.sum(axis=1), topo.B.sum(axis=1))  # Laplacian rows sum to 0
    np.testing.assert_array_equal(topo.L2, -topo.B)
    nb = topo.neighbours(5)
    assert [ln.sender for ln in nb] == [4, 6, 10]
    assert [ln.is_leader for ln in nb] == [False, False, True]
    assert all(ln.delay_s == 0.08 and ln.weight == 1.0 for ln in nb)
    assert topo.max_delay == 0.08
    assert topo.delay_steps(nb[0], 0.01) == pytest.approx(8.0)
    assert len(topo.edges()) == len(sc.network.links)
    dot = topo.to_dot()
    assert dot.startswith('digraph "network"') and "10 -> 0" in dot and "1 -> 0" in dot
    with pytest.raises(ConfigError, match="not a follower"):
        topo.neighbours(10)


def test_per_link_delay_overrides_the_default():
    data = scenario_to_dict(load_scenario("example1"))
    data["network"]["links"][0]["delay"] = 0.035
    topo = Topology.from_scenario(parse_scenario(data))
    first = data["network"]["links"][0]
    link = next(ln for ln in topo.neighbours(first["receiver"]) if ln.sender == first["sender"])
    assert link.delay_s == 0.035 and topo.max_delay == 0.08


def _circle_leaders(sc, t):
    rows = []
    for ld in sc.leaders:
        tr = ld.trajectory
        ang = tr.omega * t + tr.phase
        rows.append([tr.radius * np.cos(ang), tr.radius * np.sin(ang), tr.height])
    return np.array(rows)


def test_example_targets_lie_in_the_hull():
    for name in ("example1", "example2"):
        sc = load_scenario(name)
        topo = Topology.from_scenario(sc)
        for t in (0.0, 4.0, np.pi / 2 / 0.12):  # the last: Example 1's rectangle is a segment
            xl = _circle_leaders(sc, t)
            assert hull_distance(topo.target(xl), xl).max() <= 1e-9


def test_unreachable_followers_are_named():
    data = scenario_to_dict(load_scenario("example2"))
    # cut 7 -> 8 and 11 -> 9: followers 8 and 9 then only hear each other
    data["network"]["links"] = [
        ln for ln in data["network"]["links"] if (ln["sender"], ln["receiver"]) not in ((7, 8), (11, 9))
    ]
    with pytest.raises(TopologyError, match=r"follower\(s\) \[8, 9\] have no directed path"):
        Topology.from_scenario(parse_scenario(data))
    with pytest.raises(TopologyError, match=r"\[1\]"):
        Topology((0, 1), (2,), {0: [Link(2, 1.0, 0.0, True)], 1: []})


def test_malformed_links_are_rejected():
    with pytest.raises(TopologyError, match="marked as a leader"):
        Topology((0, 1), (2,), {0: [Link(1, 1.0, 0.0, True)]})
    with pytest.raises(TopologyError, match="weight"):
        Topology((0,), (1,), {0: [Link(1, 0.0, 0.0, True)]})
    with pytest.raises(TopologyError, match="duplicate"):
        Topology((0,), (1,), {0: [Link(1, 1.0, 0.0, True), Link(1, 2.0, 0.0, True)]})


@st.composite
def rooted_graphs(draw):
    """Random graphs satisfying Assumption 4.1: each follower (in a random order) hears a leader
    or an earlier follower (a spanning forest rooted at the leaders), plus random extra links
    (cycles allowed); random positive weights; leaders anywhere, possibly coplanar or collinear."""
    nf = draw(st.integers(1, 8))
    nl = draw(st.integers(1, 4))
    fids, lids = tuple(range(nf)), tuple(range(nf, nf + nl))
    order = draw(st.permutations(fids))
    weight = st.floats(0.05, 5.0)
    links: dict[int, dict[int, float]] = {f: {} for f in fids}
    for pos, f in enumerate(order):
        root = draw(st.sampled_from(lids + tuple(order[:pos])))
        links[f][root] = draw(weight)
    for _ in range(draw(st.integers(0, 2 * nf))):
        r = draw(st.sampled_from(fids))
        s = draw(st.sampled_from(fids + lids))
        if s != r:
            links[r][s] = draw(weight)
    incoming = {r: [Link(s, w, 0.08, s in lids) for s, w in d.items()] for r, d in links.items()}
    coords = st.floats(-20.0, 20.0)
    xl = np.array(draw(st.lists(st.tuples(coords, coords, coords), min_size=nl, max_size=nl)))
    flat = draw(st.sampled_from(["3d", "plane", "line"]))
    if flat == "plane":
        xl[:, 2] = 2.0
    elif flat == "line":
        xl = xl[:1] + np.outer(np.linspace(-1.0, 1.0, nl), xl[0] - xl[-1] + [1.0, 0.0, 0.0])
    return Topology(fids, lids, incoming), xl


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rooted_graphs())
def test_target_lies_inside_the_leaders_hull(case):
    topo, xl = case
    w = topo.convex_weights()
    assert np.all(w >= -1e-12)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    target = topo.target(xl)
    assert target.shape == (topo.nf, 3)
    assert hull_distance(target, xl).max() <= 1e-9


def test_public_surface_is_what_we_mean():
    import fomuav_link.network as network

    assert sorted(network.__all__) == sorted(
        [
            "Link",
            "Topology",
            "hull_distance",
            "hull_dimension",
            "interpolate",
            "query_time",
            "DelayedHistory",
            "HistoryRing",
            "ContainmentErrors",
            "containment_errors",
            "SlotTable",
            "build_slot_table",
            "slot_containment_errors",
            "slot_states",
            "NetworkSeries",
            "network_series",
        ]
    )
    for name in network.__all__:
        assert getattr(network, name).__doc__, name
