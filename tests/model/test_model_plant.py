"""The fractional plant against closed forms; saturation; payload; batch = alone; state restore."""

import math

import numpy as np
import pytest

from fomuav_link.errors import ConfigError, NumericalError, ScenarioError
from fomuav_link.model import (
    Actuator,
    FractionalPlant,
    PayloadSchedule,
    PlantParams,
    SinusoidSignal,
    hover_force,
)
from fomuav_link.scenario import (
    AxisSignal,
    PayloadBreakpoint,
    SinusoidTerm,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
)

ALPHA, G = 0.9, 9.81
X0 = np.array([[1.0, 2.0, 3.0]])


def _params(payload=((0.0, 0.5),), lower=(-100.0,) * 3, upper=(100.0,) * 3, v0=(0.0, 0.0, 0.0)):
    """One vehicle, G = I, no bias, no disturbance, m_u = 1.5 kg."""
    none = SinusoidSignal([AxisSignal()])
    return PlantParams(
        vehicle_ids=(0,),
        alpha=ALPHA,
        g=G,
        m_u=np.array([1.5]),
        payload=PayloadSchedule([[PayloadBreakpoint(t, m) for t, m in payload]], m_u=1.5),
        actuator=Actuator([1.0, 1.0, 1.0], none, lower, upper),
        disturbance=none,
        x0=X0.copy(),
        v0=np.array([v0], dtype=float),
    )


def _run(plant, u, steps):
    out = plant.reset()
    for k in range(steps):
        out = plant.step(u, k)
    return out


def _ml_terms(t, a=ALPHA):
    return t**a / math.gamma(1 + a), t ** (2 * a) / math.gamma(1 + 2 * a)


@pytest.mark.parametrize("memory", ["full", "soe"])
def test_constant_force_matches_the_closed_form(memory):
    """F constant: v = v0 + acc t^a/Gamma(1+a), x = x0 + v0 t^a/Gamma(1+a) + acc t^2a/Gamma(1+2a).

    v: the integrand acc is constant, which the product trapezoid integrates exactly, so v is exact
    up to rounding (full) or the SOE kernel tolerance 1e-10 (soe): asserted to 1e-12 / 1e-9 relative.
    x: the second integrand v(t) ~ t^a is replaced by its piecewise-linear interpolant; the error is
    at most I^a[|v - v_lin|](T) <= |c| h^a max_th(th^a - th) T^a/Gamma(1+a), c = acc/Gamma(1+a),
    which is asserted, together with the scheme's convergence order (theory 1 + a = 1.9)."""
    F = np.array([[1.0, -2.0, 30.0]])
    m = 2.0
    acc = F / m - np.array([0.0, 0.0, G])
    v0 = np.array([[0.3, -0.1, 0.2]])
    T = 1.0
    errors = []
    for dt, substeps in ((0.02, 2), (0.01, 2)):
        plant = FractionalPlant(_params(v0=v0[0]), dt, substeps, memory=memory, horizon=2.0)
        out = _run(plant, F, int(round(T / dt)))
        assert out.k == int(round(T / dt)) and out.t == pytest.approx(T)
        ta, t2a = _ml_terms(T)
        v_exact = v0 + acc * ta
        x_exact = X0 + v0 * ta + acc * t2a
        rel = 1e-12 if memory == "full" else 1e-9
        np.testing.assert_allclose(out.v, v_exact, rtol=rel, atol=rel)
        h = dt / substeps
        th = ALPHA ** (1 / (1 - ALPHA))
        bound = np.abs(acc / math.gamma(1 + ALPHA)) * h**ALPHA * (th**ALPHA - th) * ta + 1e-9
        err = np.abs(out.x - x_exact)
        assert np.all(err <= bound), (err, bound)
        errors.append(err.max())
        assert out.m_true[0] == 2.0 and not out.saturated.any()
        np.testing.assert_array_equal(out.u_applied, F)
    order = math.log2(errors[0] / errors[1])
    assert 1.6 < order < 2.0, order


def test_payload_step_changes_the_acceleration_at_the_step_time():
    """Payload 0.5 -> 1.5 kg at ts: v = (F/m1 - g e3) t^a/G(1+a) + F (1/m2 - 1/m1) (t-ts)^a/G(1+a).
    The trapezoid spreads the jump over the substep ending at ts, which changes v(T) by at most
    |F (1/m2 - 1/m1)| h (T - ts - h)^(a-1) / Gamma(a); asserted with that bound."""
    ts, dt, substeps, T = 0.3, 0.01, 2, 0.8
    F = np.array([[2.0, 0.0, 40.0]])
    plant = FractionalPlant(_params(payload=((0.0, 0.5), (ts, 1.5))), dt, substeps, memory="full")
    out = plant.reset()
    masses = [out.m_true[0]]
    for k in range(int(round(T / dt))):
        out = plant.step(F, k)
        masses.append(out.m_true[0])
    ks = np.arange(len(masses))
    np.testing.assert_array_equal(masses, np.where(ks * substeps * (dt / substeps) >= ts, 3.0, 2.0))
    m1, m2 = 2.0, 3.0
    acc1 = F / m1 - np.array([0.0, 0.0, G])
    jump = F * (1 / m2 - 1 / m1)
    v_exact = acc1 * T**ALPHA / math.gamma(1 + ALPHA) + jump * (T - ts) ** ALPHA / math.gamma(1 + ALPHA)
    h = dt / substeps
    bound = np.abs(jump) * h * (T - ts - h) ** (ALPHA - 1) / math.gamma(ALPHA) + 1e-12
    assert np.all(np.abs(out.v - v_exact) <= bound)
    assert np.abs(out.v - v_exact).max() > 0  # the bound is not vacuous: the scheme does smear


def test_payload_ramp_is_followed_by_m_true():
    sc = load_scenario("example2")
    data = scenario_to_dict(sc)
    data["followers"][0]["vehicle"]["payload"] = [{"t": 0.0, "mass": 0.3}, {"t": 0.05, "mass": 0.8, "ramp": 0.1}]
    data["clock"].update(duration=0.2)
    plant = FractionalPlant.from_scenario(parse_scenario(data), vehicle_ids=[0, 1])
    out = plant.reset()
    seen = [out.m_true.copy()]
    for k in range(20):
        out = plant.step(hover_force(plant.params), k)
        seen.append(out.m_true.copy())
    seen = np.array(seen)
    t = np.arange(21) * 0.01
    want = 1.5 + np.clip(0.3 + 0.5 * (t - 0.05) / 0.1, 0.3, 0.8)
    np.testing.assert_allclose(seen[:, 0], want, rtol=0, atol=1e-14)
    assert np.all(seen[:, 1] == 1.8)


def test_saturation_is_per_axis_and_the_plant_integrates_the_clipped_force():
    lower, upper = (-5.0, -5.0, 0.0), (5.0, 5.0, 45.0)
    plant = FractionalPlant(_params(lower=lower, upper=upper), 0.01, 1, memory="full")
    u_c = np.array([[20.0, -3.0, 60.0]])
    out = _run(plant, u_c, 10)
    np.testing.assert_array_equal(out.u_applied, [[5.0, -3.0, 45.0]])
    np.testing.assert_array_equal(out.saturated, [[True, False, True]])
    acc = np.array([[5.0, -3.0, 45.0]]) / 2.0 - np.array([0.0, 0.0, G])
    np.testing.assert_allclose(out.v, acc * 0.1**ALPHA / math.gamma(1 + ALPHA), rtol=1e-12)
    out = plant.step(np.array([[0.0, 0.0, -1.0]]), 10)
    np.testing.assert_array_equal(out.saturated, [[False, False, True]])
    assert out.u_applied[0, 2] == 0.0


def _varied_scenario(duration=0.3):
    """Example 2 with per-follower differences (payload, bias terms, effectiveness, bounds)."""
    data = scenario_to_dict(load_scenario("example2"))
    data["clock"].update(duration=duration)
    for i, f in enumerate(data["followers"]):
        veh = f["vehicle"]
        veh["payload"] = [
            {"t": 0.0, "mass": 0.1 * i},
            {"t": 0.05 + 0.01 * i, "mass": 0.2 + 0.05 * i, "ramp": 0.02 * (i % 3)},
        ]
        veh["effectiveness"] = [0.6 + 0.03 * i, 0.8, 0.75]
        veh["bias"]["x"] = [{"amp": 0.1 * (j + 1), "omega": 1.0 + j} for j in range(i % 4)]
        veh["saturation"]["upper"] = [4.0 + 0.2 * i, 5.0, 45.0]
    return parse_scenario(data)


def test_batch_of_ten_equals_each_vehicle_alone_bit_for_bit():
    sc = _varied_scenario()
    rng = np.random.default_rng(7)
    steps = 25
    u = rng.normal(0.0, 4.0, (steps, 10, 3)) + np.array([0.0, 0.0, 18.0])
    batch = FractionalPlant.from_scenario(sc)
    assert batch.n == 10 and batch.n_exponentials > 0
    outs = [batch.reset()] + [batch.step(u[k], k) for k in range(steps)]
    for i in range(10):
        alone = FractionalPlant.from_scenario(sc, vehicle_ids=[i])
        mine = [alone.reset()] + [alone.step(u[k, i : i + 1], k) for k in range(steps)]
        for a, b in zip(mine, outs):
            for name in ("x", "v", "m_true", "u_applied", "saturated"):
                assert np.array_equal(getattr(a, name)[0], getattr(b, name)[i]), (i, a.k, name)
    assert any(o.saturated.any() for o in outs)  # the comparison covered clipped axes


@pytest.mark.parametrize("memory", ["soe", "full"])
def test_get_state_set_state_continues_bit_identically(memory):
    sc = _varied_scenario()
    plant = FractionalPlant(PlantParams.from_scenario(sc), dt=0.01, substeps=3, memory=memory, horizon=1.0)
    rng = np.random.default_rng(3)
    u = rng.normal(0.0, 3.0, (30, 10, 3)) + np.array([0.0, 0.0, 19.0])
    plant.reset()
    for k in range(15):
        plant.step(u[k], k)
    snap = plant.get_state()
    first = [plant.step(u[k], k) for k in range(15, 30)]
    plant.set_state(snap)
    again = [plant.step(u[k], k) for k in range(15, 30)]
    other = FractionalPlant(PlantParams.from_scenario(sc), dt=0.01, substeps=3, memory=memory, horizon=1.0)
    other.set_state(snap)
    third = [other.step(u[k], k) for k in range(15, 30)]
    for a, b, c in zip(first, again, third):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
        assert np.array_equal(a.x, c.x) and np.array_equal(a.v, c.v)
    assert plant.k == 30


def test_commands_are_validated():
    plant = FractionalPlant.from_scenario(load_scenario("example2"), vehicle_ids=[2, 5])
    plant.reset()
    with pytest.raises(ConfigError, match=r"u_c: must have shape \(2, 3\)"):
        plant.step(np.zeros((3, 3)), 0)
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(NumericalError, match=r"vehicle\(s\) \[5\]"):
        plant.step(bad, 0)
    with pytest.raises(ConfigError, match="plant is at step 0"):
        plant.step(np.zeros((2, 3)), 1)
    with pytest.raises(ConfigError, match="substeps"):
        FractionalPlant(plant.params, 0.01, 0)
    with pytest.raises(ScenarioError, match="no follower with id 10"):
        PlantParams.from_scenario(load_scenario("example2"), vehicle_ids=[10])
    assert plant.k == 0  # nothing was integrated


def test_initial_state_and_hover_force_come_from_the_scenario():
    sc = load_scenario("example1")
    plant = FractionalPlant.from_scenario(sc)
    out = plant.reset()
    np.testing.assert_array_equal(out.x, [f.x0 for f in sc.followers])
    np.testing.assert_array_equal(out.v, np.zeros((4, 3)))
    np.testing.assert_array_equal(out.m_true, [1.75] * 4)
    hover = hover_force(plant.params, 3.0)
    np.testing.assert_array_equal(hover, [[0.0, 0.0, 1.5 * 9.81]] * 4)
    assert plant.substeps == 10 and plant.h == 0.01 / 10


def test_disturbance_and_bias_enter_as_the_model_says():
    """One substep with d and f: the state equals the trapezoid of the model's acceleration."""
    d = AxisSignal(x=(SinusoidTerm(0.25, 0.4),), z=(SinusoidTerm(0.3, 2.0, 0.0, "cos"),))
    f = AxisSignal(y=(SinusoidTerm(0.1, 1.0, 0.0, "cos"),))
    base = _params()
    params = PlantParams(
        vehicle_ids=(0,),
        alpha=ALPHA,
        g=G,
        m_u=base.m_u,
        payload=base.payload,
        actuator=Actuator([0.7, 0.8, 0.75], SinusoidSignal([f]), [-5.0] * 3, [5.0, 5.0, 45.0]),
        disturbance=SinusoidSignal([d]),
        x0=X0.copy(),
        v0=np.zeros((1, 3)),
    )
    h = 0.01
    plant = FractionalPlant(params, h, 1, memory="full")
    plant.reset()
    u_c = np.array([[1.0, 2.0, 30.0]])
    out = plant.step(u_c, 0)

    def acc(t):
        u = np.array([0.7, 0.8 * 2.0 + 0.1 * math.cos(t), 0.75 * 30.0])
        dd = np.array([0.25 * math.sin(0.4 * t), 0.0, 0.3 * math.cos(2.0 * t)])
        return (u + dd) / 2.0 - np.array([0.0, 0.0, G])

    # first step of the product trapezoid: I^a of a linear integrand from a0 to a1 over [0, h]
    c = h**ALPHA / math.gamma(ALPHA + 2)
    v1 = c * (ALPHA * acc(0.0) + acc(h))
    np.testing.assert_allclose(out.v[0], v1, rtol=1e-13)
    np.testing.assert_allclose(out.x[0], X0[0] + c * v1, rtol=1e-13)


def _same(a, b) -> bool:
    """Bit-identical, recursively (dicts of arrays, None, ints)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[key], b[key]) for key in a)
    if a is None or b is None or isinstance(a, (int, np.integer)):
        return a == b
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    "memory,substeps,ids",
    [
        ("soe", 10, [0]),
        ("soe", 1, None),
        ("soe", 3, [1, 4, 9]),
        ("full", 10, [2, 3]),
        ("full", 1, None),
        ("short", 10, [0, 5]),
        ("alpha1", 3, [1, 2]),
    ],
)
def test_the_fast_plant_is_bit_identical_to_the_step_by_step_reference(memory, substeps, ids):
    """Golden comparison: the fused, batched plant against plant_reference.ReferencePlant (two
    RLIntegrals, one substep at a time): states, outputs and get_state() dicts, every step."""
    import dataclasses

    from plant_reference import ReferencePlant

    from fomuav_link.fractional import ShortMemory

    sc = _varied_scenario()
    params = PlantParams.from_scenario(sc, ids)
    mem = {"short": ShortMemory(0.004), "alpha1": "soe"}.get(memory, memory)
    if memory == "alpha1":
        params = dataclasses.replace(params, alpha=1.0)
    steps = 30 if memory == "full" else 60
    fast = FractionalPlant(params, dt=0.01, substeps=substeps, memory=mem, horizon=2.0)
    ref = ReferencePlant(params, dt=0.01, substeps=substeps, memory=mem, horizon=2.0)
    rng = np.random.default_rng(substeps)
    u = rng.normal(0.0, 4.0, (steps, params.n, 3)) + np.array([0.0, 0.0, 19.0])
    fast.reset()
    for k in range(steps):
        out = fast.step(u[k], k)
        x, v, m, ua, sat = ref.step(u[k], k)
        assert _same(out.x, x) and _same(out.v, v), f"step {k}: max |dx| = {np.max(np.abs(out.x - x)):.3e}"
        assert _same(out.m_true, m) and _same(out.u_applied, ua) and _same(out.saturated, sat)
    state, rstate = fast.get_state(), ref.get_state()
    assert state["k"] == steps and all(_same(state[key], rstate[key]) for key in ("x", "v", "iv", "ix"))
    assert np.max(np.abs(out.x - params.x0)) > 1e-4  # it moved
