"""A real vehicle process driven in lockstep by a plain pymavlink client over UDP.

One run (60 steps of 10 ms, a constant force setpoint) checks: the trajectory against the closed
form, telemetry against the vehicle's own float64 state, that state against the in-process
plant, the .tlog through pymavlink's mavlogdump, and a clean SIGINT exit.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
from mavclient import Client, stop
from sitl_scenarios import PAYLOAD, clean_scenario_dict

from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import parse_scenario
from fomuav_link.transport import wire
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US, read_tlog
from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET

STEPS = 60


def _drive(client: Client, force_neu: np.ndarray, steps: int, dt_ms: int = 10) -> dict:
    """Arm, then for each step wait for its LOCAL_POSITION_NED and answer with the force setpoint."""
    client.connect()
    client.arm(1)
    f = wire.neu_to_ned(force_neu)
    lpn = {}
    for k in range(steps + 1):
        lpn[k] = client.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == k * dt_ms)
        if k < steps:
            client.send(
                client.mav.set_position_target_local_ned_encode(
                    k * dt_ms, 1, 1, 1, FORCE_SET, 0, 0, 0, 0, 0, 0, f[0], f[1], f[2], 0, 0
                )
            )
    return lpn


def test_constant_force_run(scenario_file, vehicles):
    sc = parse_scenario(clean_scenario_dict())
    proc, base, logs = vehicles.start("0", "--scenario", str(scenario_file), "--steps", str(STEPS))
    force = np.array([0.9, -0.45, 20.0])
    with Client(base) as client:
        lpn = _drive(client, force, STEPS)
        rc, err = stop(proc)
        assert rc == 0, err
        client.poll(0.2)  # what the vehicle sent after our last read is still queued here
        received, sent = list(client.received), list(client.sent)

    data = np.load(logs / "vehicle_0.npz")
    assert data["x"].shape == (STEPS + 1, 3) and data["u_c"].shape == (STEPS, 3)
    assert not data["failsafe"].any() and data["armed"].all()
    np.testing.assert_array_equal(
        data["u_c"], np.tile(wire.setpoint_roundtrip(force, "force", 1.5, 9.81, 45.0), (STEPS, 1))
    )

    # 1. closed form: D^a v = c, D^a x = v with c = F/m - g e3 constant:
    #    v = c t^a / Gamma(1+a) (exact in the product trapezoid: the integrand is constant) and
    #    x = x0 + c t^(2a) / Gamma(1+2a). The trapezoid interpolates v ~ t^a linearly on each plant
    #    step h; its error is O(h^(1+a)) with a constant below 1 (the first step's interpolation
    #    error of t^a, <= 0.1 h^a, weighted by the kernel over h), so |c| h^(1+a) bounds it.
    #    The wire rounds the force to float32 first: we use the float64 force the vehicle applied.
    a, g, m = sc.model.alpha, sc.model.g, sc.vehicle.m_u + PAYLOAD
    u = data["u_c"][0]
    c = u / m - np.array([0.0, 0.0, g])
    t = data["t"]
    x0 = np.array(sc.follower(0).x0)
    x_exact = x0 + np.outer(t ** (2 * a), c) / math.gamma(1 + 2 * a)
    v_exact = np.outer(t**a, c) / math.gamma(1 + a)
    h = sc.clock.dt / sc.clock.plant_substeps
    tol = float(np.abs(c).max()) * h ** (1 + a)
    assert np.abs(data["x"] - x_exact).max() <= tol
    assert np.abs(data["x"] - x_exact).max() > 0  # a real integration, not the formula
    np.testing.assert_allclose(data["v"], v_exact, rtol=1e-9, atol=1e-12)

    # 2. LOCAL_POSITION_NED is the vehicle's float64 state rounded to float32 (NED): vx..vz the
    #    physical dx/dt over the step (m/s); the a-order velocity travels in DEBUG_VECT v_alpha
    dt = sc.clock.dt
    v_alpha = {m.time_usec // 1000: m for m in received if m.get_type() == "DEBUG_VECT" and m.name == "v_alpha"}
    for k, msg in lpn.items():
        x_ned = wire.f32(wire.neu_to_ned(data["x"][k]))
        xdot = (data["x"][k] - data["x"][k - 1]) / dt if k else np.zeros(3)
        assert (msg.x, msg.y, msg.z) == tuple(x_ned), k
        assert (msg.vx, msg.vy, msg.vz) == tuple(wire.f32(wire.neu_to_ned(xdot))), k
        va = v_alpha[msg.time_boot_ms]
        assert (va.x, va.y, va.z) == tuple(wire.f32(wire.neu_to_ned(data["v"][k]))), k
    assert lpn[STEPS].vz < -0.1  # climbing at a physical rate, NED

    # 3. the vehicle's state is the in-process plant's under the same inputs
    plant = FractionalPlant.from_scenario(sc, [0])
    out = plant.reset()
    xs = [out.x[0]]
    for k in range(STEPS):
        xs.append(plant.step(data["u_c"][k][None, :], k).x[0])
    assert np.abs(np.array(xs) - data["x"]).max() <= 1e-12

    # 4. the .tlog holds every message in and out, in order, with simulated-time stamps
    tlog = read_tlog(logs / "vehicle_0.tlog")
    assert tlog.trailing_bytes == 0
    stamps = [r.t_us for r in tlog.records]
    assert stamps == sorted(stamps) and stamps[0] == LOCKSTEP_EPOCH_US
    assert stamps[-1] == LOCKSTEP_EPOCH_US + STEPS * 10_000
    dump = subprocess.run(
        [
            sys.executable,
            "-m",
            "pymavlink.tools.mavlogdump",
            "--show-source",
            "--show-seq",
            str(logs / "vehicle_0.tlog"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    rows = []
    for line in dump.stdout.splitlines():
        m = re.match(r"\S+ \S+: (\w+) \{.*\} srcSystem=(\d+) srcComponent=(\d+) seq=(\d+)", line)
        assert m, line
        rows.append((m.group(1), int(m.group(2)), int(m.group(4))))
    assert len(rows) == len(tlog.records)
    from_vehicle = [(n, s) for n, sysid, s in rows if sysid == 1]
    from_client = [(n, s) for n, sysid, s in rows if sysid == 245]
    assert len(from_vehicle) + len(from_client) == len(rows)
    assert from_vehicle == [(msg.get_type(), msg.get_seq()) for msg in received]
    # our first HEARTBEATs may predate the vehicle's socket: the log holds the rest, in order
    sent_ids = [(msg.get_type(), msg.get_seq()) for msg in sent]
    lost = sent_ids[: len(sent_ids) - len(from_client)]
    assert from_client == sent_ids[len(lost) :]
    assert all(name == "HEARTBEAT" for name, _ in lost)
    assert sum(1 for n, _ in from_client if n == "SET_POSITION_TARGET_LOCAL_NED") == STEPS
