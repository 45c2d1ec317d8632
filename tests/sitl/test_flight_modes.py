"""The flight state machine flies PX4's AUTO modes on Example 2's plant with the ground plane, in
process and deterministic (no sockets): rest on the ground at boot, take-off, reposition, RTL
(climb, return above home, land), landed detection and auto-disarm, disarm refused in the air."""

from __future__ import annotations

import math

import numpy as np
from fomuav_link.sitl.flight import LANDED_IN_AIR, LANDED_ON_GROUND, Flight, FlightConfig
from fomuav_link.sitl.ground import Ground

from fomuav_link.control.autopilot import Autopilot, AutopilotLimits
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import ControllerSpec, load_scenario
from fomuav_link.transport.px4_modes import Mode


class Vehicle:
    """One Example-2 vehicle: plant, ground, flight, stepped like the emulator steps it."""

    def __init__(self):
        sc = load_scenario("example2")
        self.dt = dt = sc.clock.dt
        self.plant = FractionalPlant.from_scenario(sc, [0])
        c, aps = sc.controller, sc.autopilot
        gains = {f: getattr(c, f) for f in ("lambda1", "lambda2", "rho", "k1", "k2", "gamma_m", "m_hat0")}
        spec = ControllerSpec(**gains, switching=aps.switching, phi=aps.phi)
        limits = AutopilotLimits(aps.xy_speed, aps.up_speed, aps.down_speed)
        ap = Autopilot(spec, alpha=sc.model.alpha, g=sc.model.g, dt=dt, limits=limits)
        self.texts: list[str] = []
        cfg = FlightConfig(dt, False, Mode.HOLD, 0.5, 0.0)
        self.flight = Flight(cfg, aps, ap, lambda sev, t: self.texts.append(t), lambda: None)
        self.ground = Ground(0.0, 1, dt)
        self.out = self.plant.reset()
        self.ground.reset(self.out)
        self.k = 0

    @property
    def x(self) -> np.ndarray:
        return self.out.x[0]

    def run(self, seconds: float, until=None) -> bool:
        """Step up to ``seconds``; True as soon as ``until()`` holds."""
        for _ in range(int(round(seconds / self.dt))):
            self.flight.observe(self.k, self.out.x[0], bool(self.ground.contact[0]))
            if until is not None and until():
                return True
            u = self.flight.force(self.out.x[0], self.out.v[0], None)
            self.out = self.ground.settle(self.plant, self.plant.step(u[None, :], self.k))
            self.k += 1
        return until is None


def test_boot_take_off_reposition_rtl_land_and_auto_disarm():
    veh = Vehicle()
    fl = veh.flight
    x0 = veh.x.copy()  # 1 m up at boot (the scenario's x0): it falls and rests on the ground
    assert veh.run(3.0, lambda: fl.landed)
    rest = veh.x.copy()
    assert rest[2] == 0.0 and np.allclose(rest[:2], x0[:2], atol=0.05)
    assert fl.landed_state() == LANDED_ON_GROUND and not fl.armed
    veh.run(1.0)
    assert np.array_equal(veh.x, rest)  # at rest: the ground holds it, nothing drifts
    assert fl.arm()[0] and fl.takeoff(math.nan)[0] and fl.mode is Mode.TAKEOFF
    assert veh.run(10.0, lambda: fl.mode is Mode.HOLD)
    assert abs(veh.x[2] - 2.5) < 0.3 and fl.landed_state() == LANDED_IN_AIR
    ok, _ = fl.disarm()
    assert not ok and fl.armed and "Disarming denied: not landed" in veh.texts  # PX4: not in the air
    target = rest + np.array([3.0, 0.0, 3.0])
    assert fl.reposition(target)[0]
    assert veh.run(10.0, lambda: np.linalg.norm(veh.x - target) < 0.1)
    fl.set_setting("rtl_alt", 4.0)
    assert fl.set_mode(Mode.RTL)[0]
    assert veh.run(15.0, lambda: fl.rtl_leg == 2)  # climbed to home + 4 m, back above home
    assert abs(veh.x[2] - 4.0) < 0.5 and np.linalg.norm(veh.x[:2] - rest[:2]) < 0.3
    assert veh.run(20.0, lambda: fl.landed)
    assert veh.run(fl.spec.disarm_land + 1.0, lambda: not fl.armed)  # COM_DISARM_LAND after landing
    assert "Disarmed by landing" in veh.texts and fl.mode is Mode.HOLD and fl.auto_disarms == 1
    assert veh.x[2] == 0.0 and np.linalg.norm(veh.x[:2] - rest[:2]) < 0.3


def test_armed_on_the_ground_without_taking_off_disarms_after_the_preflight_time():
    veh = Vehicle()
    fl = veh.flight
    assert veh.run(3.0, lambda: fl.landed)
    assert fl.arm()[0]
    k_armed = veh.k
    assert veh.run(fl.spec.disarm_preflight + 1.0, lambda: not fl.armed)
    assert (veh.k - k_armed) * veh.dt >= fl.spec.disarm_preflight
    assert "Disarmed: no takeoff" in veh.texts and veh.x[2] == 0.0


def test_armed_without_setpoints_holds_position_through_the_payload_step():
    # armed at boot, 1 m up (the scenario's x0), no setpoint: HOLD holds it through the payload
    # step 0.3 -> 0.8 kg at t = 10 s, with Example 2's faults, bias and disturbances
    veh = Vehicle()
    fl = veh.flight
    fl.observe(0, veh.x, False)
    assert fl.arm()[0] and fl.mode is Mode.HOLD
    x_hold = veh.x.copy()
    drift = []
    veh.run(30.0, lambda: drift.append(float(np.linalg.norm(veh.x - x_hold))) and False)
    assert max(drift) < 0.3, max(drift)
    assert veh.out.m_true[0] == 1.5 + 0.8  # the payload step happened during the hold
    assert fl.ap.m_hat > (1.5 + 0.3) / 0.75  # the estimate followed the heavier vehicle (m / g_z, SPEC 3.5)
