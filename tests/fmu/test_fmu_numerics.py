"""The FMU against closed forms and against the Python plant (same formulas, same order)."""

import math

import fmpy
import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import apply_overrides, load_scenario

ALPHA, M_U, G = 0.9, 1.5, 9.81
U_C = np.array([1.0, -0.5, 20.0])  # N, inside the default bounds (|u_xy| <= 5, 0 <= u_z <= 45)
X0, V0 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.3, 0.0])


def _constant_force_run(path, h, soe, stop=2.0):
    start = {
        "memory_soe": soe,
        "h": h,
        "soe_horizon": stop,
        "alpha": ALPHA,
        "m_u": M_U,
        "g": G,
        "u_c_x": U_C[0],
        "u_c_y": U_C[1],
        "u_c_z": U_C[2],
        "x0_x": X0[0],
        "v0_y": V0[1],
    }
    r = fmpy.simulate_fmu(
        str(path),
        stop_time=stop,
        output_interval=0.01,
        start_values=start,
        output=["x", "y", "z", "vx", "vy", "vz", "m_true"],
    )
    t = r["time"][:, None]
    x = np.stack([r["x"], r["y"], r["z"]], axis=1)
    v = np.stack([r["vx"], r["vy"], r["vz"]], axis=1)
    return t, x, v, r["m_true"]


def test_constant_force_matches_the_fractional_double_integrator(fractional_fmu):
    """x = x0 + v0 t^a/G(1+a) + (F/m - g e3) t^2a/G(1+2a): v exact (linear integrand), x to the
    scheme's order (~1 + a) in h."""
    acc = U_C / M_U - np.array([0.0, 0.0, G])
    errs = {}
    for h in (2e-3, 1e-3):
        t, x, v, m = _constant_force_run(fractional_fmu, h, soe=False)
        assert len(t) == 201 and t[-1, 0] == pytest.approx(2.0)
        v_exact = V0 + acc * t**ALPHA / math.gamma(1 + ALPHA)
        x_exact = X0 + V0 * t**ALPHA / math.gamma(1 + ALPHA) + acc * t ** (2 * ALPHA) / math.gamma(1 + 2 * ALPHA)
        assert np.max(np.abs(v - v_exact)) < 1e-12
        errs[h] = np.max(np.abs(x - x_exact))
        assert np.all(m == M_U)
    order = math.log2(errs[2e-3] / errs[1e-3])
    assert 1.6 < order < 2.1, errs
    assert errs[1e-3] < 1e-6
    # the sum-of-exponentials memory reproduces full memory to ~its kernel tolerance
    _, x_soe, v_soe, _ = _constant_force_run(fractional_fmu, 1e-3, soe=True)
    _, x_full, v_full, _ = _constant_force_run(fractional_fmu, 1e-3, soe=False)
    assert np.max(np.abs(x_soe - x_full)) < 1e-10 and np.max(np.abs(v_soe - v_full)) < 1e-10


def _pd_force(x, v, x_hold, m_guess, gz):
    """A plain PD hover law (commanded force, N): keeps the open-loop test's states bounded."""
    u = -2.0 * (x - x_hold) - 3.0 * v
    u[:, 2] += m_guess * G
    u[:, 2] /= gz
    return u


@pytest.mark.slow
def test_open_loop_recorded_inputs_match_the_python_plant(fractional_fmu):
    """Example 2 vehicles (faults, payload step at 10 s, disturbances), soe memory, 60 s at
    dt = 10 ms with 10 plant substeps: the inputs recorded from the Python run, fed to both."""
    sc = load_scenario("example2")
    assert sc.clock.dt == 0.01 and sc.clock.plant_substeps == 10 and sc.numerics.memory == "soe"
    ids = [0, 7]
    py = FractionalPlant.from_scenario(sc, ids)
    veh = sc.vehicle_of(0)
    with FMUPlant(fractional_fmu, sc, ids) as fp:
        a, b = py.reset(), fp.reset()
        assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v) and np.array_equal(a.m_true, b.m_true)
        x_hold = a.x.copy()
        worst_x = worst_v = 0.0
        for k in range(sc.clock.steps):
            u = _pd_force(a.x, a.v, x_hold, 2.0, veh.effectiveness[2])
            a, b = py.step(u, k), fp.step(u, k)
            worst_x = max(worst_x, float(np.max(np.abs(a.x - b.x))))
            worst_v = max(worst_v, float(np.max(np.abs(a.v - b.v))))
            assert np.array_equal(a.m_true, b.m_true) and np.array_equal(a.u_applied, b.u_applied)
            assert np.array_equal(a.saturated, b.saturated) and a.t == b.t and a.k == b.k
    assert b.t == pytest.approx(60.0)
    assert np.all(np.abs(b.x - x_hold) < 5.0)  # bounded: a meaningful absolute tolerance
    print(f"open loop 60 s: max |x_py - x_fmu| = {worst_x:.3e} m, max |v_py - v_fmu| = {worst_v:.3e}")
    # bit-identical: same formulas, same order, the same libm for every transcendental function
    assert worst_x == 0.0, f"positions differ by {worst_x:.3e} m"
    assert worst_v == 0.0, f"velocities differ by {worst_v:.3e}"


def test_full_memory_beyond_4096_steps_is_bit_identical_to_the_python_plant(fractional_fmu):
    """Full memory, 5000 internal steps: weights at every lag through libm (pow, tgamma) on both
    sides and the C code's transcription of numpy's pairwise summation give the same bits."""
    sc = apply_overrides(load_scenario("example2"), duration=0.5, memory="full")
    sc = _with_substeps(sc, 100)  # h = 0.1 ms: 5000 internal steps in 50 control steps
    ids = [3]
    py = FractionalPlant.from_scenario(sc, ids)
    rng = np.random.default_rng(11)
    with FMUPlant(fractional_fmu, sc, ids) as fp:
        py.reset(), fp.reset()
        for k in range(sc.clock.steps):
            u = rng.uniform(-4.0, 4.0, size=(1, 3)) + np.array([0.0, 0.0, 26.0])
            a, b = py.step(u, k), fp.step(u, k)
            assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v), f"step {k}: {a.x - b.x}"
    assert py.k * py.substeps == 5000 and np.max(np.abs(a.x - py.params.x0)) > 1e-3


def _with_substeps(sc, substeps):
    from fomuav_link.scenario import parse_scenario, scenario_to_dict

    data = scenario_to_dict(sc)
    data["clock"]["plant_substeps"] = substeps
    return parse_scenario(data)


def test_at_alpha_1_the_fmu_is_the_double_integrator_closed_form(fractional_fmu):
    """Integer order through the same C code: v = v0 + acc t, x = x0 + v0 t + acc t^2 / 2, exact to
    rounding (the trapezoid integrates the constant acc and the linear v exactly)."""
    m = 2.0
    start = {"alpha": 1.0, "h": 1e-3, "soe_horizon": 2.0, "m_u": m, "g": G, "memory_soe": True}
    start |= {f"u_c_{a}": float(u) for a, u in zip("xyz", U_C)} | {"x0_x": X0[0], "v0_y": V0[1]}
    r = fmpy.simulate_fmu(
        str(fractional_fmu),
        stop_time=2.0,
        output_interval=0.01,
        start_values=start,
        output=["x", "y", "z", "vx", "vy", "vz", "m_true"],
    )
    t = r["time"][:, None]
    acc = U_C / m - np.array([0.0, 0.0, G])
    assert len(t) == 201 and np.all(r["m_true"] == m)
    x = np.stack([r["x"], r["y"], r["z"]], axis=1)
    v = np.stack([r["vx"], r["vy"], r["vz"]], axis=1)
    np.testing.assert_allclose(v, V0 + acc * t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(x, X0 + V0 * t + 0.5 * acc * t**2, rtol=1e-12, atol=1e-12)
