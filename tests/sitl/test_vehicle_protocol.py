"""The vehicle's MAVLink protocol (commands, intervals, requests, attitude) over real loopback
sockets, driving a VehicleEndpoint directly (no plant, no emulator loop)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from fomuav_link.sitl.telemetry import VehicleSnapshot, attitude_from_force
from fomuav_link.sitl.vehicle import VehicleEndpoint, VehicleParams
from mavclient import Client

from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US

PARAMS = VehicleParams(
    vehicle_id=4,
    m_u=1.5,
    g=9.81,
    max_thrust=45.0,
    dt=0.01,
    home=(47.0, 8.0, 400.0),
    epoch_us=LOCKSTEP_EPOCH_US,
    lockstep=True,
)


def _snap(k: int, u=(0.0, 0.0, 14.7)) -> VehicleSnapshot:
    return VehicleSnapshot(k, 10 * k, np.array([1.0, 2.0, 3.0]), np.zeros(3), 1.8, np.array(u), False, False)


@pytest.fixture
def link_and_client():
    ep = MavlinkEndpoint(PARAMS.system_id, 1, bind=("127.0.0.1", 0))
    with ep:
        link = VehicleEndpoint(PARAMS, ep)
        link.begin_step(_snap(0))
        with Client(ep.address[1]) as client:
            yield link, client


def _pump(link: VehicleEndpoint, client: Client, msg, k: int = 0, want: str = "COMMAND_ACK"):
    client.send(msg)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        if link.ep.wait(0.05):
            link.handle(link.ep.receive(), k)
            break
    return client.wait_for(want, timeout=2.0)


def _got(client: Client, mtype: str):
    """The newest received ``mtype`` (it may have come in the same datagram as another one)."""
    client.poll(0.1)
    found = [m for m in client.received if m.get_type() == mtype]
    assert found, f"no {mtype}"
    return found[-1]


def test_commands_requests_and_intervals(link_and_client):
    link, c = link_and_client
    mav, sysid = c.mav, PARAMS.system_id
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0))
    assert (ack.command, ack.result) == (31000, 3)  # unknown command: UNSUPPORTED
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0))
    assert ack.result == 0
    av = _got(c, "AUTOPILOT_VERSION")
    assert av.capabilities & 8192 and av.uid == sysid  # MAVLink 2 capable
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 512, 0, 24, 0, 0, 0, 0, 0, 0))
    assert ack.result == 0 and _got(c, "GPS_RAW_INT").fix_type == 3  # GPS_RAW_INT, as PX4 SITL
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 512, 0, 11030, *[math.nan] * 6))
    assert ack.result == 2  # nothing to send: DENIED (unused params NaN, as MAVSDK sends them)
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 511, 0, 32, 50_000, 0, 0, 0, 0, 0))
    assert ack.result == 0 and link.periods[32] == 5  # LOCAL_POSITION_NED every 5 steps
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 511, 0, 30, -1, 0, 0, 0, 0, 0))
    assert ack.result == 0 and link.periods[30] == 0  # ATTITUDE off
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0))
    assert ack.result == 0 and link.flight.mode.name == "POSCTL"  # DO_SET_MODE: p2 main, p3 sub
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 176, 0, 1, 9, 0, 0, 0, 0, 0))
    assert ack.result == 1  # unknown main mode: TEMPORARILY_REJECTED (PX4)
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 176, 0, 1, 6, 0, *[math.nan] * 4))
    assert ack.result == 0 and link.flight.mode.name == "OFFBOARD"  # lockstep: the stream is the barrier
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 511, 0, 0, 1e6, 0, 0, 0, 0, 0))
    assert ack.result == 4  # HEARTBEAT's interval: FAILED, as PX4
    ack = _pump(link, c, mav.command_int_encode(sysid, 1, 1, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0))
    assert ack.result == 0 and link.armed  # COMMAND_INT works too
    c.poll(0.1)
    c.received.clear()
    for k in range(1, 11):
        link.begin_step(_snap(k))
    c.poll(0.2)
    got = [m for m in c.received if m.get_type() in ("LOCAL_POSITION_NED", "ATTITUDE", "NAMED_VALUE_FLOAT")]
    # a stream of period P falls due at k = -vehicle_id mod P (vehicles of one process staggered)
    assert [m.time_boot_ms for m in got if m.get_type() == "LOCAL_POSITION_NED"] == [10, 60]
    assert not any(m.get_type() == "ATTITUDE" for m in got)
    assert [m.time_boot_ms for m in got if m.get_type() == "NAMED_VALUE_FLOAT"] == [10 * k for k in range(1, 11)]
    assert all(m.name == "m_true" and m.value == np.float32(1.8) for m in got if m.get_type() == "NAMED_VALUE_FLOAT")
    assert not any(m.get_type() in ("SYSTEM_TIME", "HEARTBEAT") for m in c.received)  # 1 s streams: not yet
    link.begin_step(_snap(96))  # the 1 s streams of vehicle 4: k = 96, 196, ...
    st = _got(c, "SYSTEM_TIME")
    assert (st.time_unix_usec, st.time_boot_ms) == (LOCKSTEP_EPOCH_US + 960_000, 960)
    hb = _got(c, "HEARTBEAT")
    assert hb.base_mode & 128 and hb.custom_mode == 6 << 16
    ack = _pump(link, c, mav.command_long_encode(sysid, 1, 511, 0, 32, 0, 0, 0, 0, 0, 0))
    assert link.periods[32] == 1  # 0 restores the default (every step)


@pytest.mark.parametrize(
    "u", [(0.0, 0.0, 10.0), (3.0, 0.0, 10.0), (0.0, -2.0, 10.0), (1.0, 2.0, 5.0), (-4.0, 1.0, 0.5), (0.0, 0.0, 0.0)]
)
def test_attitude_points_the_thrust_axis_along_the_force(u):
    roll, pitch = attitude_from_force(u)
    # body z axis in NED for ZYX Euler angles with yaw 0; thrust acts along -z_body
    zb = np.array([math.sin(pitch) * math.cos(roll), -math.sin(roll), math.cos(pitch) * math.cos(roll)])
    f_ned = np.array([u[0], u[1], -u[2]])
    if np.linalg.norm(f_ned) == 0:
        assert (roll, pitch) == (0.0, 0.0)
    else:
        np.testing.assert_allclose(-zb, f_ned / np.linalg.norm(f_ned), atol=1e-12)
