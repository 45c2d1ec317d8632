"""A PX4 user's flight, unchanged: MAVSDK-Python on ``udpin://0.0.0.0:14540`` against ``fomuav sitl
--id 0 --clock realtime`` with no other flags (PX4's ports), Example 2's payload step and faults.

Uses PX4's fixed default ports, so it takes the machine-wide flock on
``/tmp/fomuav-default-ports.lock`` (other agents run tests concurrently)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from mavclient import spawn_sitl, stop, wait_until

mavsdk = pytest.importorskip("mavsdk", reason="mavsdk (test extra) is not installed")
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402


def _ned(tel) -> np.ndarray:
    p = tel.position_velocity_ned().position
    return np.array([p.north_m, p.east_m, p.down_m])


@pytest.mark.slow
def test_mavsdk_flies_the_px4_routine(default_ports, tmp_path):
    logs = tmp_path / "logs"
    proc = spawn_sitl(["--id", "0", "--clock", "realtime"], logs)  # no other flags: PX4's ports
    try:
        cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        with mavsdk.Mavsdk(cfg) as sdk:
            assert sdk.add_any_connection("udpin://0.0.0.0:14540") == mavsdk.ConnectionResult.SUCCESS
            system = sdk.first_autopilot(10.0)
            assert system is not None and system.autopilot_type() == mavsdk.Autopilot.PX4
            tel, act, off, par = Telemetry(system), Action(system), Offboard(system), Param(system)
            params = par.get_all_params()
            names = {p.name for p in (*params.float_params, *params.int_params)}
            assert {"MIS_TAKEOFF_ALT", "FOM_PAYLOAD", "FOM_G_X", "COM_OF_LOSS_T", "MAV_SYS_ID"} <= names
            assert par.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
            assert par.get_param_int("MAV_SYS_ID") == 1  # int params bytewise, as PX4
            wait_until(lambda: tel.health().is_armable, 10, "is_armable")
            wait_until(lambda: tel.landed_state() == LandedState.ON_GROUND, 10, "on ground before arming")
            act.arm()
            assert tel.armed() or wait_until(tel.armed, 3, "armed")
            act.takeoff()
            wait_until(
                lambda: tel.flight_mode() == FlightMode.HOLD and tel.position().relative_altitude_m > 2.3,
                20,
                "take-off",
            )
            time.sleep(0.5)
            alt = tel.position().relative_altitude_m
            assert abs(alt - 2.5) < 0.3, alt  # MIS_TAKEOFF_ALT above the ground (z = 0)
            start = _ned(tel)
            off.set_position_ned(PositionNedYaw(*start.tolist(), 0.0))
            off.start()
            wait_until(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 5, "OFFBOARD")
            goal = start + np.array([5.0, 0.0, 0.0])
            off.set_position_ned(PositionNedYaw(*goal.tolist(), 0.0))
            wait_until(lambda: np.linalg.norm(_ned(tel) - goal) < 0.3, 20, "position setpoint 5 m north")
            before = _ned(tel)
            off.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 0.0))
            time.sleep(2.0)
            moved = _ned(tel) - before
            assert moved[1] > 1.0 and abs(moved[0]) < 0.5, moved  # east at ~1 m/s
            off.stop()  # -> HOLD
            wait_until(lambda: tel.flight_mode() == FlightMode.HOLD, 5, "HOLD")
            time.sleep(0.5)
            a = _ned(tel)
            time.sleep(5.0)
            drift = float(np.linalg.norm(_ned(tel) - a))
            assert drift < 0.3, drift
            act.land()
            wait_until(lambda: tel.landed_state() == LandedState.ON_GROUND, 30, "landed")
            wait_until(lambda: not tel.armed(), 10, "auto-disarm")
    finally:
        rc, err = stop(proc)
    assert rc == 0, err
    data = np.load(logs / "vehicle_0.npz")
    t, x = data["t"], data["x"]
    assert t[-1] > 10.0 and data["m_true"][-1] == pytest.approx(1.5 + 0.8)  # flew through the payload step
    assert x[-1, 2] == 0.0 and not data["armed"][-1]  # at rest on the ground, disarmed
