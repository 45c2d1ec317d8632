"""The plant's live API: a parameter set at step k acts from the step k -> k+1 on, refusals change
nothing, and a restart is a Caputo process from a new initial time (what ground contact uses)."""

from __future__ import annotations

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import load_scenario, parse_scenario, scenario_to_dict


def _clean(n: int = 2) -> FractionalPlant:
    d = scenario_to_dict(load_scenario("example2"))
    v = d["vehicle"]
    v.update(effectiveness=[1.0, 1.0, 1.0], bias={}, disturbance={}, payload=[{"t": 0.0, "mass": 0.3}])
    v["saturation"] = {"lower": [-100.0] * 3, "upper": [100.0] * 3}
    for f in d["followers"]:
        f["vehicle"] = dict(v)
    return FractionalPlant.from_scenario(parse_scenario(d), list(range(n)))


def test_a_parameter_acts_from_the_next_step_and_only_on_its_vehicle():
    a, b = _clean(), _clean()
    u = np.tile([1.0, 0.0, 20.0], (2, 1))
    a.reset(), b.reset()
    for k in range(5):
        xa, xb = a.step(u, k), b.step(u, k)
    b.set_parameter(0, "payload", 0.8)
    b.set_parameter(1, "effectiveness", 0.5, axis=0)
    assert b.parameter(0, "payload") == 0.8 and b.parameter(1, "effectiveness", 0) == 0.5
    np.testing.assert_array_equal(xa.x, xb.x)  # nothing moved yet
    oa, ob = a.step(u, 5), b.step(u, 5)
    assert ob.m_true[0] == 2.3 and ob.m_true[1] == oa.m_true[1] == 1.8
    assert ob.u_applied[1, 0] == 0.5 and oa.u_applied[1, 0] == 1.0
    assert ob.x[0, 2] < oa.x[0, 2]  # heavier: lower


@pytest.mark.parametrize(
    "name, value, axis",
    [
        ("payload", -1.0, None),
        ("effectiveness", 0.0, 2),
        ("lower", 200.0, 0),
        ("bias_scale", np.nan, 1),
        ("mass", 1.0, None),
        ("payload", 1.0, 0),
    ],
)
def test_refused_parameters_change_nothing(name, value, axis):
    p = _clean(1)
    p.reset()
    before = (p.parameter(0, "payload"), p.params.actuator.effectiveness.copy(), p.params.actuator.lower.copy())
    with pytest.raises(ConfigError):
        p.set_parameter(0, name, value, axis)
    after = (p.parameter(0, "payload"), p.params.actuator.effectiveness, p.params.actuator.lower)
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and np.array_equal(before[2], after[2])


def test_restart_is_a_fresh_caputo_process_from_the_new_state():
    p = _clean(2)
    p.reset()
    u = np.tile([0.5, -0.2, 15.0], (2, 1))
    for k in range(30):
        out = p.step(u, k)
    x_rest = np.array([[out.x[0, 0], out.x[0, 1], 0.0]])
    p.restart([0], x_rest, np.zeros((1, 3)))
    fresh = _clean(1)
    fresh.params.x0[...] = x_rest
    fresh._new_integrals()
    fresh.reset()
    other = out.x[1].copy()
    for k in range(30, 60):
        out = p.step(u, k)
        ref = fresh.step(u[:1], k - 30)
        np.testing.assert_allclose(out.x[0], ref.x[0], rtol=0, atol=1e-12)
    assert not np.allclose(out.x[1], other)  # the other vehicle kept its own memory and moved on
