"""Time signals, payload schedules and the actuator: closed forms, per-axis behaviour, batch = alone."""

import math

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.model import Actuator, PayloadSchedule, SinusoidSignal
from fomuav_link.scenario import AxisSignal, PayloadBreakpoint, SinusoidTerm


def _sig(*axes):
    return AxisSignal(*(tuple(SinusoidTerm(*t) for t in ax) for ax in axes))


SIG_A = _sig([(0.15, 1.0)], [(0.12, 1.0, 0.0, "cos")], [(0.1, 1.5)])
SIG_B = _sig([(0.2, 0.3, 0.5), (-0.05, 2.0, 0.0, "cos")], [], [(0.25, 0.5), (0.1, 0.5, 1.0), (0.3, 7.0)])


def test_sinusoid_signal_matches_its_closed_form_per_vehicle():
    sig = SinusoidSignal([SIG_A, SIG_B])
    for t in (0.0, 0.37, 10.0, 59.99):
        got = sig.value(t)
        assert got.shape == (2, 3)
        want_a = [0.15 * math.sin(t), 0.12 * math.cos(t), 0.1 * math.sin(1.5 * t)]
        want_b = [
            0.2 * math.sin(0.3 * t + 0.5) - 0.05 * math.cos(2.0 * t),
            0.0,
            0.25 * math.sin(0.5 * t) + 0.1 * math.sin(0.5 * t + 1.0) + 0.3 * math.sin(7.0 * t),
        ]
        np.testing.assert_allclose(got, [want_a, want_b], rtol=0, atol=1e-15)


def test_sinusoid_signal_batch_alone_and_values_agree_bit_for_bit():
    signals = [SIG_A, SIG_B, AxisSignal(), SIG_B, SIG_A]
    batch = SinusoidSignal(signals)
    alone = [SinusoidSignal([s]) for s in signals]
    ts = [0.001 * j for j in range(0, 20000, 997)]
    many = batch.values(ts)
    for r, t in enumerate(ts):
        row = batch.value(t)
        assert np.array_equal(row, many[r])
        for i, a in enumerate(alone):
            assert np.array_equal(a.value(t)[0], row[i])
    assert batch.n_terms == 3 + 5  # distinct (omega, phase, fn) terms across vehicles


def test_empty_signal_is_zero():
    sig = SinusoidSignal([AxisSignal(), AxisSignal()])
    assert np.array_equal(sig.value(3.0), np.zeros((2, 3)))
    assert sig.values([1.0, 2.0]).shape == (2, 2, 3)


def test_payload_step_takes_the_new_mass_at_the_step_time():
    sched = PayloadSchedule([[PayloadBreakpoint(0.0, 0.3), PayloadBreakpoint(10.0, 0.8)]], m_u=1.5)
    assert sched.mass(0.0)[0] == 0.3
    assert sched.mass(np.nextafter(10.0, 0.0))[0] == 0.3
    assert sched.mass(10.0)[0] == 0.8
    assert sched.total_mass(60.0)[0] == 1.5 + 0.8


def test_payload_ramp_is_linear_and_exact_at_its_ends():
    bps = [PayloadBreakpoint(1.0, 0.2), PayloadBreakpoint(4.0, 1.2, ramp=2.0), PayloadBreakpoint(8.0, 0.0, ramp=0.5)]
    sched = PayloadSchedule([bps, [PayloadBreakpoint(0.0, 0.5)]], m_u=[1.5, 2.0])
    ts = np.array([0.0, 0.999, 1.0, 4.0, 4.5, 5.0, 6.0, 7.0, 8.25, 8.5, 9.0])
    got = sched.mass(ts)
    assert got.shape == (len(ts), 2)
    want = [0.0, 0.0, 0.2, 0.2, 0.45, 0.7, 1.2, 1.2, 0.6, 0.0, 0.0]
    np.testing.assert_allclose(got[:, 0], want, rtol=0, atol=1e-15)
    assert got[3, 0] == 0.2 and got[6, 0] == 1.2 and got[9, 0] == 0.0  # exact at ramp ends
    assert np.all(got[:, 1] == 0.5)
    np.testing.assert_array_equal(sched.total_mass(ts), got + [1.5, 2.0])
    for r, t in enumerate(ts):  # scalar and vector evaluation agree
        assert np.array_equal(sched.mass(float(t)), got[r])


def test_payload_rejects_overlapping_breakpoints():
    with pytest.raises(ConfigError, match=r"schedules\[0\]\[1\]"):
        PayloadSchedule([[PayloadBreakpoint(0.0, 0.2, ramp=2.0), PayloadBreakpoint(1.0, 0.5)]])


def test_actuator_saturates_per_axis():
    act = Actuator([0.5, 0.8, 1.0], SinusoidSignal([AxisSignal(), AxisSignal()]), [-5.0, -5.0, 0.0], [5.0, 5.0, 45.0])
    u_c = np.array([[20.0, -20.0, 30.0], [4.0, -1.0, -3.0]])
    out = act.apply(u_c, 0.0)
    np.testing.assert_array_equal(out.u, [[5.0, -5.0, 30.0], [2.0, -0.8, 0.0]])
    np.testing.assert_array_equal(out.saturated, [[True, True, False], [False, False, True]])


def test_actuator_applies_effectiveness_and_bias():
    bias = SinusoidSignal([SIG_A])
    act = Actuator([0.7, 0.8, 0.75], bias, [-5.0, -5.0, 0.0], [5.0, 5.0, 45.0])
    t = 2.5
    out = act.apply(np.array([[1.0, 2.0, 20.0]]), t)
    want = np.array([0.7, 1.6, 15.0]) + bias.value(t)[0]
    np.testing.assert_array_equal(out.u[0], want)
    assert not out.saturated.any()


def test_actuator_rejects_bad_bounds_and_effectiveness():
    sig = SinusoidSignal([AxisSignal()])
    with pytest.raises(ConfigError, match="lower"):
        Actuator([1, 1, 1], sig, [0, 0, 5], [1, 1, 5])
    with pytest.raises(ConfigError, match="effectiveness"):
        Actuator([1, 1.2, 1], sig, [-1, -1, -1], [1, 1, 1])


def test_public_surface_is_what_we_mean():
    import fomuav_link.model as model

    assert sorted(model.__all__) == sorted(
        [
            "SinusoidSignal",
            "PayloadSchedule",
            "Actuator",
            "ActuatorOutput",
            "PlantParams",
            "PlantOutput",
            "FractionalPlant",
            "hover_force",
        ]
    )
    for name in model.__all__:
        assert getattr(model, name).__doc__, name


def test_values_with_every_axis_filled_agree_with_value_bit_for_bit():
    full = AxisSignal(
        *([SinusoidTerm(amp=-0.2, omega=1.3, phase=0.4), SinusoidTerm(amp=0.1, omega=0.0, fn="cos")],) * 3
    )
    sig = SinusoidSignal([full, full, full])
    ts = [0.0, 1e-3, 2.5, 17.0, 1e4]
    many = sig.values(ts)
    assert all(np.array_equal(sig.value(t), many[r]) for r, t in enumerate(ts))
    assert np.all(many != 0.0)


@pytest.mark.parametrize("ramp", [0.0, 0.5])
def test_payload_grid_equals_the_elementwise_mass_bit_for_bit(ramp):
    sched = PayloadSchedule(
        [[PayloadBreakpoint(0.0, 0.3), PayloadBreakpoint(10.0, 0.8, ramp)], [PayloadBreakpoint(4.0, 0.25)]],
        m_u=[1.5, 1.7],
    )
    h = 1e-3
    for j0 in (0, 3990, 3995, 4000, 9995, 10_000, 10_300, 10_496, 20_000):  # grids across, at and between steps
        ts = [(j0 + i) * h for i in range(11)]
        grid = sched.total_mass_grid(ts)
        assert grid.shape == (11, 2) and grid.tobytes() == sched.total_mass(np.array(ts)).tobytes(), j0
    assert not sched.total_mass_grid([20.0, 20.001]).flags.writeable or ramp > 0  # a cached row is shared, read-only
