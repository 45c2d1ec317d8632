"""MAVSDK-Python (a real, independent MAVLink client) discovers a vehicle and reads our state."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fomuav_link.sitl.telemetry import global_position
from mavclient import Client, free_port_block, spawn_sitl, stop, wait_until
from sitl_scenarios import clean_scenario_dict

from fomuav_link.scenario import dump_scenario_toml, parse_scenario
from fomuav_link.transport import wire

mavsdk = pytest.importorskip("mavsdk", reason="mavsdk (test extra) is not installed")
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402


def test_mavsdk_discovers_autopilot_and_reads_position(vehicles, tmp_path):
    d = clean_scenario_dict()
    for v in (d["vehicle"], *[f["vehicle"] for f in d["followers"]]):
        v["setpoint_timeout"] = 30.0  # the vehicle waits at step 20 while MAVSDK reads
    sc = parse_scenario(d)
    path = tmp_path / "mavsdk.toml"
    path.write_text(dump_scenario_toml(sc))
    home = sc.sitl.home
    base = free_port_block(2)
    listen = base + 1  # MAVSDK listens here, the vehicle pushes telemetry to it (--out)
    logs = tmp_path / "logs"
    proc = spawn_sitl(
        [
            "--id",
            "0",
            "--port",
            str(base),
            "--scenario",
            str(path),
            "--steps",
            "100",
            "--out",
            f"udp:127.0.0.1:{listen}",
        ],
        logs,
    )
    vehicles.procs.append(proc)
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    with mavsdk.Mavsdk(cfg) as sdk, Client(base) as client:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{listen}") == mavsdk.ConnectionResult.SUCCESS
        system = sdk.first_autopilot(10.0)
        assert system is not None and system.has_autopilot()
        assert system.get_system_id() == 1 and system.autopilot_type() == mavsdk.Autopilot.PX4
        assert system.vehicle_type() == mavsdk.Vehicle.MULTICOPTER
        tel = Telemetry(system)
        # drive 20 lockstep steps with a pymavlink client, then let the vehicle wait at step 20
        client.connect()
        client.arm(1)
        for k in range(20):
            client.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
            client.send(
                client.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, 512, *[0.0] * 6, 1.0, 0.5, -25.0, 0, 0)
            )
        client.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 200)
        time.sleep(0.5)  # MAVSDK gets the re-sent telemetry of step 20 (every 0.2 s)
        wait_until(tel.armed, 3.0, "armed state")
        assert tel.flight_mode() == FlightMode.OFFBOARD
        pv = tel.position_velocity_ned()
        pos = tel.position()
    rc, err = stop(proc)
    assert rc == 0, err
    data = np.load(logs / "vehicle_0.npz")
    assert data["x"].shape[0] == 21
    x_ned = wire.f32(wire.neu_to_ned(data["x"][20]))
    v_ned = wire.f32(wire.neu_to_ned((data["x"][20] - data["x"][19]) / sc.clock.dt))  # dx/dt, m/s
    assert (pv.position.north_m, pv.position.east_m, pv.position.down_m) == tuple(x_ned)
    np.testing.assert_allclose([pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s], v_ned, rtol=1e-6)
    lat, lon, _alt, rel, *_ = global_position(data["x"][20], np.zeros(3), home)
    assert abs(pos.latitude_deg - lat * 1e-7) < 1e-9 and abs(pos.longitude_deg - lon * 1e-7) < 1e-9
    assert abs(pos.relative_altitude_m - rel * 1e-3) < 1e-6
    assert data["x"][20, 0] > data["x"][0, 0]  # it moved, so the match is not the initial state
