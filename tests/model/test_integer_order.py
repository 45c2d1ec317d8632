"""alpha = 1, the integer-order sanity case, through the same code path as 0 < alpha < 1: the
operators' limits (I^0 = identity, D^1 = backward difference), the plant and the FMU against the
closed form of a double integrator, the surface, and Example 2 in the simulator (the FMU:
tests/fmu/test_fmu_numerics.py; the distributed run: tests/cosim/test_run_output.py)."""

import math

import numpy as np
import pytest

from fomuav_link.control.surface import SlidingSurface, sig
from fomuav_link.errors import ScenarioError
from fomuav_link.fractional import CaputoDerivative, RLIntegral
from fomuav_link.metrics import compute_metrics
from fomuav_link.model import Actuator, FractionalPlant, PayloadSchedule, PlantParams, SinusoidSignal
from fomuav_link.scenario import AxisSignal, PayloadBreakpoint, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.sim import simulate

G, M = 9.81, 2.0
F = np.array([1.0, -2.0, 30.0])  # N
X0, V0 = np.array([1.0, 2.0, 3.0]), np.array([0.3, -0.1, 0.2])
ACC = F / M - np.array([0.0, 0.0, G])


def _closed_form(t):
    """x (.., 3) m and v (.., 3) m/s of the double integrator under F at times ``t``."""
    t = np.asarray(t, dtype=float)[..., None]
    return X0 + V0 * t + 0.5 * ACC * t**2, V0 + ACC * t


def _with_alpha(name: str, alpha: float):
    d = scenario_to_dict(load_scenario(name))
    d["model"]["alpha"] = alpha
    return parse_scenario(d)


def test_the_scenario_takes_alpha_1_and_refuses_more():
    assert _with_alpha("example2", 1.0).model.alpha == 1.0
    with pytest.raises(ScenarioError, match=r"model\.alpha.*\(0, 1\]"):
        _with_alpha("example2", 1.01)


def test_the_operators_at_the_integer_ends_are_the_identity_and_the_backward_difference():
    rng = np.random.default_rng(3)
    g = rng.normal(size=(50, 2, 3))
    i0 = RLIntegral(0.0, 0.01, (2, 3))
    assert all(np.array_equal(i0.push(s), s) for s in g)  # I^0 g = g, the first sample too
    d1 = CaputoDerivative(1.0, 0.01, (2, 3))
    out = [d1.push(s) for s in g]
    assert np.array_equal(out[0], np.zeros((2, 3)))
    assert all(np.array_equal(out[n], (g[n] - g[n - 1]) / 0.01) for n in range(1, 50))
    assert d1.n_exponentials == 0 and i0.n_exponentials == 0
    # continuous in the order: D^a of a smooth signal at a = 1 - 1e-6 is D^1 to ~1e-5 relative
    t = np.arange(200) * 0.01
    y = np.sin(t)[:, None]
    da = CaputoDerivative(1.0 - 1e-6, 0.01, (1,), memory="full")
    near = np.array([da.push(s) for s in y])
    d1 = CaputoDerivative(1.0, 0.01, (1,))
    exact = np.array([d1.push(s) for s in y])
    np.testing.assert_allclose(near, exact, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("memory", ["full", "soe"])
def test_the_plant_at_alpha_1_is_the_double_integrator_closed_form(memory):
    """Constant force: acc is constant and v linear in t, which the trapezoid integrates exactly:
    x = x0 + v0 t + acc t^2 / 2 and v = v0 + acc t to rounding."""
    none = SinusoidSignal([AxisSignal()])
    params = PlantParams(
        vehicle_ids=(0,),
        alpha=1.0,
        g=G,
        m_u=np.array([1.5]),
        payload=PayloadSchedule([[PayloadBreakpoint(0.0, M - 1.5)]], m_u=1.5),
        actuator=Actuator([1.0, 1.0, 1.0], none, (-100.0,) * 3, (100.0,) * 3),
        disturbance=none,
        x0=X0[None, :].copy(),
        v0=V0[None, :].copy(),
    )
    plant = FractionalPlant(params, 0.01, 10, memory=memory, horizon=2.0)
    out = plant.reset()
    for k in range(200):
        out = plant.step(F[None, :], k)
        x, v = _closed_form((k + 1) * 0.01)
        np.testing.assert_allclose(out.x[0], x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.v[0], v, rtol=1e-12, atol=1e-12)


def test_the_surface_at_alpha_1_uses_e_itself_for_the_article_s_d_to_the_a_minus_1():
    rng = np.random.default_rng(5)
    surf = SlidingSurface(1.0, 0.01, 4, 2.0, 1.6, 0.6, with_velocity=True)
    for _ in range(5):
        e, ev = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
        np.testing.assert_array_equal(surf.step(e, ev), ev + ((e + 2.0 * e) + 1.6 * sig(e, 0.6)))


@pytest.mark.slow
def test_example2_at_alpha_1_runs_in_the_simulator_and_contains_the_swarm_like_alpha_near_1():
    sc = _with_alpha("example2", 1.0)
    sc_near = _with_alpha("example2", 0.999)
    short = {"clock": {**scenario_to_dict(sc)["clock"], "duration": 20.0}}
    r1 = simulate(parse_scenario({**scenario_to_dict(sc), **short}))
    r0 = simulate(parse_scenario({**scenario_to_dict(sc_near), **short}))
    m1, m0 = compute_metrics(r1), compute_metrics(r0)
    assert m1.status == "completed" and math.isfinite(m1.convergence_time)
    # the integer order is the continuous end of the family (not a special case that behaves apart)
    assert abs(m1.convergence_time - m0.convergence_time) < 0.5
    assert m1.hull_distance_final == pytest.approx(m0.hull_distance_final, rel=0.1)
    assert m1.hull_distance_final < 0.25  # the 80 ms delay's 0.19 m, as at alpha = 0.9
