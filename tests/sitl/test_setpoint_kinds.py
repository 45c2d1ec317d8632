"""Each setpoint kind, encoded by pymavlink, is applied by a real vehicle process bit for bit as
``wire.setpoint_roundtrip`` predicts (the simulator's ``--wire mavlink`` rounding)."""

from __future__ import annotations

import numpy as np
from mavclient import Client, stop

from fomuav_link.scenario import load_scenario
from fomuav_link.transport import wire

IGNORE_POS_VEL_YAW = 1 | 2 | 4 | 8 | 16 | 32 | 1024 | 2048
FORCE_SET = 512
IGNORE_BODY_RATES = 1 | 2 | 4
KINDS = ("force", "acceleration", "attitude")


def encode(client: Client, kind: str, u: np.ndarray, ms: int, m_u: float, g: float, max_thrust: float):
    mav = client.mav
    if kind == "force":
        f = wire.neu_to_ned(u)
        return mav.set_position_target_local_ned_encode(
            ms, 1, 1, 1, IGNORE_POS_VEL_YAW | FORCE_SET, 0, 0, 0, 0, 0, 0, f[0], f[1], f[2], 0, 0
        )
    if kind == "acceleration":
        a = wire.neu_to_ned(wire.force_to_acceleration(u, m_u, g))
        return mav.set_position_target_local_ned_encode(
            ms, 1, 1, 1, IGNORE_POS_VEL_YAW, 0, 0, 0, 0, 0, 0, a[0], a[1], a[2], 0, 0
        )
    q, thrust = wire.force_to_attitude(u, max_thrust)
    return mav.set_attitude_target_encode(ms, 1, 1, IGNORE_BODY_RATES, list(q), 0, 0, 0, thrust)


def test_every_kind_bit_for_bit(vehicles):
    sc = load_scenario("example2")  # faults on: u_c is what the autopilot commands, before them
    veh = sc.vehicle_of(0)
    steps = 30
    rng = np.random.default_rng(7)
    u_c = np.column_stack([rng.uniform(-5, 5, steps), rng.uniform(-5, 5, steps), rng.uniform(8, 30, steps)])
    u_c[3] = [0.0, 0.0, 17.0]  # straight up: identity quaternion
    proc, base, logs = vehicles.start("0", "--steps", str(steps))
    with Client(base) as client:
        client.connect()
        client.arm(1)
        for k in range(steps):
            client.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
            client.send(encode(client, KINDS[k % 3], u_c[k], 10 * k, veh.m_u, sc.model.g, veh.max_thrust))
        client.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10 * steps)
    rc, err = stop(proc)
    assert rc == 0, err
    applied = np.load(logs / "vehicle_0.npz")["u_c"]
    assert applied.shape == (steps, 3)
    for k in range(steps):
        expected = wire.setpoint_roundtrip(u_c[k], KINDS[k % 3], veh.m_u, sc.model.g, veh.max_thrust)
        assert applied[k].tobytes() == expected.tobytes(), (k, KINDS[k % 3], applied[k], expected)
    # the wire rounding is really there (float32), and the kinds differ in how they round
    assert np.any(applied != u_c)
    assert np.abs(applied - u_c).max() < 1e-5
