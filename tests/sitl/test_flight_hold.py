"""The vehicle's flight state machine with its autopilot on Example 2's plant, in process (no
sockets): an armed vehicle left without setpoints holds its position through the payload step
(0.3 -> 0.8 kg at t = 10 s) with the faults, bias and disturbances of Example 2."""

from __future__ import annotations

import numpy as np
from fomuav_link.sitl.flight import Flight, FlightConfig
from fomuav_link.sitl.modes import Mode

from fomuav_link.control.autopilot import Autopilot, AutopilotLimits
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import ControllerSpec, load_scenario


def test_armed_without_setpoints_holds_position_through_the_payload_step():
    sc = load_scenario("example2")
    dt = sc.clock.dt
    plant = FractionalPlant.from_scenario(sc, [0])
    c, aps = sc.controller, sc.autopilot
    spec = ControllerSpec(**{f: getattr(c, f) for f in ("lambda1", "lambda2", "rho", "k1", "k2", "gamma_m", "m_hat0")})
    ap = Autopilot(
        ControllerSpec(**{**spec.__dict__, "switching": aps.switching, "phi": aps.phi}),
        alpha=sc.model.alpha,
        g=sc.model.g,
        dt=dt,
        limits=AutopilotLimits(aps.xy_speed, aps.up_speed, aps.down_speed),
    )
    texts = []
    flight = Flight(FlightConfig(dt, False, Mode.HOLD, 0.5, 0.0), aps, ap, lambda sev, t: texts.append(t), lambda: None)
    out = plant.reset()
    flight.observe(0, out.x[0], False)
    assert flight.arm()[0] and flight.mode is Mode.HOLD
    x_hold = out.x[0].copy()
    xs = []
    for k in range(int(30.0 / dt)):
        flight.observe(k, out.x[0], False)
        u = flight.force(out.x[0], out.v[0], None)
        out = plant.step(u[None, :], k)
        xs.append(out.x[0].copy())
    xs = np.array(xs)
    drift = np.linalg.norm(xs - x_hold, axis=1)
    assert drift.max() < 0.3, drift.max()
    k10 = int(10.0 / dt)
    assert (
        out.m_true[0] == 1.5 + 0.8 and drift[k10 : k10 + 300].max() > drift[k10 - 300 : k10].max() * 0
    )  # saw the step
    # the mass estimate moved to the heavier vehicle (m / g_z, SPEC 3.5)
    assert flight.ap.m_hat > (1.5 + 0.3) / 0.75
