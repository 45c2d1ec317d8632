"""The follower controller process's loop, in process: Follower and LeaderProcess on a MemoryBus,
the vehicle an in-process plant behind the VehicleAccess seam. Milliseconds, no sockets; the
same numbers as the simulator with the MAVLink wire's rounding (the cosim tests do it over real
MAVLink and zenoh)."""

from __future__ import annotations

import threading

import numpy as np
from fomuav_link.controllers.follower import Follower
from fomuav_link.controllers.leader import LeaderProcess
from fomuav_link.controllers.vehicle_client import LinkStats
from fomuav_link.launch.swarm import swarm_scenario

from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import apply_overrides
from fomuav_link.sim import simulate
from fomuav_link.transport import wire
from fomuav_link.transport.bus import MemoryBus


class PlantVehicle:
    """A vehicle without MAVLink: the plant stepped on each setpoint, the wire's float32 rounding
    applied where the MAVLink vehicle applies it (telemetry out, setpoint in)."""

    def __init__(self, scenario, uav: int):
        self.plant = FractionalPlant.from_scenario(scenario, [uav])
        veh = scenario.vehicle_of(uav)
        self.kind, self.m_u, self.max_thrust = scenario.controller.setpoint, veh.m_u, veh.max_thrust
        self.g = scenario.model.g
        self.stats = LinkStats()
        self.x: list[np.ndarray] = []
        self.k = 0

    def open(self):
        self.out = self.plant.reset()
        self.x.append(self.out.x[0].copy())
        return self

    def close(self) -> None:
        pass

    def connect(self, timeout: float) -> None:
        pass

    def arm(self, timeout: float) -> None:
        pass

    def wait_state(self, k: int, timeout: float, newest: bool = False):
        assert k == self.k
        x, v = wire.telemetry_roundtrip(self.out.x, self.out.v)
        return k, x[0], v[0]

    def send_step(self, k: int, u_c, signals=None, scalars=None) -> None:
        u = wire.setpoint_roundtrip(np.asarray(u_c)[None, :], self.kind, np.array([self.m_u]), self.g,
                                    np.array([self.max_thrust]))  # fmt: skip
        self.out = self.plant.step(u, k)
        self.x.append(self.out.x[0].copy())
        self.k = k + 1
        self.stats.setpoints += 1


def test_a_follower_on_a_memory_bus_computes_what_the_simulator_computes(tmp_path):
    sc = apply_overrides(swarm_scenario(1, 2, duration=0.5), switching="boundary")
    (uav,) = sc.follower_ids
    bus = MemoryBus()
    leaders = [LeaderProcess(sc, lid, bus.session(), tmp_path, start_timeout=10.0) for lid in sc.leader_ids]
    threads = [threading.Thread(target=lp.run) for lp in leaders]
    for th in threads:
        th.start()
    vehicle = PlantVehicle(sc, uav)
    try:
        stats = Follower(sc, uav, bus.session(), vehicle, tmp_path, start_timeout=10.0, step_timeout=10.0).run()
    finally:
        for th in threads:
            th.join(10.0)
    assert stats.status == "completed", stats.message
    assert all(lp.stats.status == "completed" for lp in leaders)

    ref = simulate(sc, wire="mavlink")
    rec = np.load(tmp_path / f"controller_{uav}.npz")
    assert np.array_equal(np.array(vehicle.x), ref.x[:, 0])  # bit for bit, every step
    assert np.array_equal(rec["u_c"], ref.u_c[:, 0]) and np.array_equal(rec["m_hat"], ref.m_hat[:, 0])
    assert np.array_equal(rec["e"], ref.e[:, 0]) and np.array_equal(rec["s"], ref.s[:, 0])
    assert np.abs(np.array(vehicle.x)[-1] - np.array(vehicle.x)[0]).max() > 1e-3  # it moved
