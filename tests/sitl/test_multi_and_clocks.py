"""Several vehicles in one process (the plant barrier), the realtime clock, and CLI errors."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from mavclient import Client, stop
from sitl_scenarios import clean_scenario_dict

from fomuav_link.cli import main as fomuav_main
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import parse_scenario
from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET


def _sp(c: Client, k: int, f):
    return c.mav.set_position_target_local_ned_encode(10 * k, c.target, 1, 1, FORCE_SET, *[0.0] * 6, *f, 0, 0)


def test_three_vehicles_one_process_lockstep_barrier(scenario_file, vehicles):
    proc, base, logs = vehicles.start("0-2", "--scenario", str(scenario_file), "--steps", "12", n_ports=3)
    clients = [Client(base + i) for i in range(3)]
    forces = np.array([[1.0, 0.0, -18.0], [0.0, -1.0, -20.0], [-0.5, 0.5, -22.0]])  # NED
    try:
        for i, c in enumerate(clients):
            c.target = i + 1
            hb = c.connect()
            assert hb.get_srcSystem() == i + 1
            c.arm(i + 1)
        # the barrier: vehicles 0 and 1 answer step 0, vehicle 2 does not (yet)
        for i in (0, 1):
            clients[i].wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 0)
            clients[i].send(_sp(clients[i], 0, forces[i]))
        wrong = clients[1].mav.set_position_target_local_ned_encode(0, 1, 1, 1, FORCE_SET, *[0.0] * 9, 0, 0)
        clients[1].send(wrong)  # addressed to system 1 on vehicle 1's (system 2) port
        time.sleep(0.3)
        clients[0].poll(0.0)
        assert {m.time_boot_ms for m in clients[0].received if m.get_type() == "LOCAL_POSITION_NED"} == {0}
        clients[2].send(_sp(clients[2], 0, forces[2]))
        for k in range(1, 12):
            for i, c in enumerate(clients):
                c.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
                c.send(_sp(c, k, forces[i]))
        for c in clients:
            c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 120)
    finally:
        for c in clients:
            c.close()
    rc, err = stop(proc)
    assert rc == 0, err
    sc = parse_scenario(clean_scenario_dict())
    plant = FractionalPlant.from_scenario(sc, [0, 1, 2])
    plant.reset()
    runs = [np.load(logs / f"vehicle_{i}.npz") for i in range(3)]
    for k in range(12):
        out = plant.step(np.array([r["u_c"][k] for r in runs]), k)
        for i in range(3):
            assert np.abs(out.x[i] - runs[i]["x"][k + 1]).max() <= 1e-12
    summaries = [json.loads((logs / f"vehicle_{i}_summary.json").read_text()) for i in range(3)]
    assert [s["system_id"] for s in summaries] == [1, 2, 3]
    assert summaries[1]["rejected"] == {"wrong_target": 1} and summaries[0]["rejected"] == {}
    assert all(s["steps_done"] == 12 and s["setpoints_accepted"] == 12 for s in summaries)


def test_realtime_clock_runs_at_the_wall_rate(scenario_file, vehicles):
    steps = 60
    proc, base, logs = vehicles.start(
        "0", "--scenario", str(scenario_file), "--clock", "realtime", "--steps", str(steps)
    )
    with Client(base) as c:
        c.target = 1
        c.connect()
        c.arm(1)
        t_arm = time.monotonic()
        arrivals = {}
        while time.monotonic() - t_arm < 3.0 and steps * 10 not in arrivals:
            for m in c.poll(0.05):
                if m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms not in arrivals:
                    arrivals[m.time_boot_ms] = time.monotonic()
                    c.send(_sp(c, m.time_boot_ms // 10, (0.0, 0.0, -20.0)))
        assert steps * 10 in arrivals
    rc, err = stop(proc)
    assert rc == 0, err
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["steps_done"] == steps and s["clock"] == "realtime"
    assert s["late_steps"] >= s["deadline_misses"] >= 0
    # simulated time follows the wall clock: 0.6 s of simulation took about 0.6 s
    span = arrivals[steps * 10] - arrivals[10]
    assert 0.9 * (steps - 1) * 0.01 <= span <= (steps - 1) * 0.01 + 0.2 + 0.01 * s["deadline_misses"]
    d = np.load(logs / "vehicle_0.npz")
    assert not d["failsafe"].any() and np.all(d["u_c"][1:, 2] == 20.0)


def _armed_realtime(vehicles, scenario_file, steps: int):
    """A realtime vehicle, its connected client (armed) and the wall time of arming."""
    proc, base, logs = vehicles.start(
        "0", "--scenario", str(scenario_file), "--clock", "realtime", "--steps", str(steps)
    )
    c = Client(base)
    c.target = 1
    c.connect()
    c.arm(1)
    return proc, logs, c, time.monotonic()


def test_realtime_time_begins_with_the_first_setpoints(scenario_file, vehicles):
    """Real time: an armed vehicle holds step 0 until its first setpoint (the controllers'
    start-up is not charged to the first steps), then runs at the wall rate."""
    proc, logs, c, t_arm = _armed_realtime(vehicles, scenario_file, 30)
    with c:
        while time.monotonic() - t_arm < 0.3:  # 30 steps of wall time, well inside the 0.5 s timeout
            c.poll(0.05)
        stamps = {m.time_boot_ms for m in c.received if m.get_type() == "LOCAL_POSITION_NED"}
        assert stamps == {0}, f"time moved before the first setpoint: {sorted(stamps)[:5]}"
        c.send(_sp(c, 0, (0.0, 0.0, -20.0)))
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 100, timeout=3.0)
    rc, err = stop(proc)
    assert rc == 0, err
    d = np.load(logs / "vehicle_0.npz")
    assert d["u_c"][0, 2] == 20.0 and not d["failsafe"][:10].any()


def test_realtime_time_begins_after_the_setpoint_timeout_without_setpoints(scenario_file, vehicles):
    proc, logs, c, t_arm = _armed_realtime(vehicles, scenario_file, 80)
    with c:
        m = c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 100, timeout=5.0)
        waited = time.monotonic() - t_arm
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 800, timeout=5.0)
    rc, err = stop(proc)
    assert rc == 0, err
    # 0.5 s of setpoint timeout before time begins, then 0.1 s of steps; never stuck at step 0
    assert m.time_boot_ms >= 100 and 0.5 <= waited, f"time began {waited:.2f} s after arming"
    fs = np.load(logs / "vehicle_0.npz")["failsafe"]
    assert not fs[:40].any() and fs[60:].all()  # the vehicle's own timeout counts from the start


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--ids", "0-99"], "--ids"),
        (["--id", "0", "--signing-key", "abcd"], "--signing-key"),
        (["--id", "0", "--plant", "matlab"], "--plant"),
        (["--id", "0", "--out", "tcp:1:2"], "--out"),
    ],
)
def test_cli_errors_name_the_flag(argv, needle, capsys, tmp_path):
    assert fomuav_main(["sitl", *argv, "--log-dir", str(tmp_path)]) == 2
    assert needle in capsys.readouterr().err


def test_lockstep_needs_whole_milliseconds(tmp_path, capsys):
    from fomuav_link.scenario import dump_scenario_toml

    path = tmp_path / "odd.toml"
    path.write_text(dump_scenario_toml(parse_scenario(clean_scenario_dict(dt=0.0025, duration=1.0))))
    assert fomuav_main(["sitl", "--id", "0", "--scenario", str(path), "--log-dir", str(tmp_path)]) == 2
    assert "whole number of milliseconds" in capsys.readouterr().err


@pytest.mark.slow
def test_silent_peer_is_dropped(tmp_path, vehicles):
    from fomuav_link.scenario import dump_scenario_toml

    d = clean_scenario_dict()
    d["sitl"] = {**d.get("sitl", {}), "peer_timeout": 0.4}
    path = tmp_path / "peers.toml"
    path.write_text(dump_scenario_toml(parse_scenario(d)))
    proc, base, logs = vehicles.start("0", "--scenario", str(path))
    with Client(base) as c:
        c.connect()
        assert c.poll(0.5)  # re-sent telemetry while we are a peer
        time.sleep(1.6)  # silent for > peer_timeout + the 1 s expiry period
        c.poll(0.0)
        assert c.poll(0.6) == []  # dropped: nothing more comes
    rc, err = stop(proc, signal.SIGTERM)
    assert rc == 0, err  # SIGTERM is a clean shutdown too
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["peers_dropped"] == 1 and len(s["peers"]) == 1
