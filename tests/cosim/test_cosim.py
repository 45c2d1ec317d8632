"""The distributed co-simulation against the in-process simulator, with real processes.

Every test starts real ``fomuav sitl`` / ``controller`` / ``leader`` processes talking MAVLink
over UDP and zenoh over TCP on 127.0.0.1 (free ports picked per test), and compares the
trajectories with :func:`fomuav_link.sim.simulate` on the same scenario with ``wire="mavlink"``.
Runs are short (0.5-1 s simulated) with boundary-layer switching (SPEC 6).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fomuav_link.controllers.vehicle_client import SIGNALS_EVERY
from fomuav_link.launch.launcher import log_tail
from fomuav_link.launch.run_cli import RunOptions, run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields
from pymavlink import mavutil

from fomuav_link._cli_sim import open_plant
from fomuav_link.scenario import apply_overrides, dump_scenario_toml, load_scenario
from fomuav_link.sim import simulate

TOL = 1e-9  # m, SPEC 6


def _isolate(sc, port_block, setpoint_timeout=5.0, **run):
    """Free ports; start-up and setpoint timeouts that a loaded CI machine does not trip (a
    vehicle that times out in lockstep steps on without its controller and ends the run)."""
    n = len(sc.followers) + len(sc.leaders)
    return with_fields(
        sc,
        sitl={"base_port": port_block(n), "lockstep_timeout": setpoint_timeout},
        zenoh={"base_port": port_block(n + 1)},
        run={"start_timeout": 120.0, **run},
        vehicle={"setpoint_timeout": setpoint_timeout},
    )


def _agree(dist, ref) -> float:
    assert dist.x.shape == ref.x.shape
    return float(np.max(np.abs(dist.x - ref.x)))


@pytest.mark.slow
def test_fomuav_run_cli_matches_sim_and_writes_the_run_directory(tmp_path, port_block):
    out = tmp_path / "run"
    scenario = tmp_path / "example2.toml"  # Example 2 with a setpoint timeout a loaded machine cannot trip
    scenario.write_text(dump_scenario_toml(with_fields(load_scenario("example2"), vehicle={"setpoint_timeout": 5.0})))
    sitl_port, zenoh_port = port_block(12), port_block(13)  # 10 followers and 2 leaders are vehicles
    cmd = [
        sys.executable,
        "-m",
        "fomuav_link",
        "run",
        str(scenario),
        "--duration",
        "0.5",
        "--switching",
        "boundary",
        "--out",
        str(out),
        "--sitl-port",
        str(sitl_port),
        "--zenoh-port",
        str(zenoh_port),
        "--start-timeout",
        "120",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "completed" in proc.stdout
    for name in ("report.md", "metrics.json", "timeseries.npz", "scenario.toml", "processes.json"):
        assert (out / name).exists(), name
    assert len(list(out.glob("*.png"))) >= 4
    assert sorted(p.name for p in (out / "vehicles").glob("vehicle_*.tlog")) == sorted(
        f"vehicle_{i}.tlog" for i in range(12)
    )  # followers and leaders (kinematic vehicles, sysid 11 and 12)
    got = np.load(out / "timeseries.npz")
    sc = apply_overrides(load_scenario("example2"), duration=0.5, switching="boundary")
    ref = simulate(sc, wire="mavlink")
    assert np.max(np.abs(got["x"] - ref.x)) <= TOL
    assert np.max(np.abs(got["m_hat"] - ref.m_hat)) <= 1e-9
    # the float32 wire matters: the float64 simulation is measurably different
    assert np.max(np.abs(got["x"] - simulate(sc, wire="none").x)) > 1e-9
    # the controller's signals landed in its vehicle's tlog, stamped with their step
    ctl = np.load(out / "signals" / "controller_3.npz")
    mlog = mavutil.mavlink_connection(str(out / "vehicles" / "vehicle_3.tlog"))
    s_seen, m_seen = {}, {}
    while (m := mlog.recv_match(type=["DEBUG_VECT", "NAMED_VALUE_FLOAT"])) is not None:
        if m.get_type() == "DEBUG_VECT" and m.name == "s":
            s_seen[m.time_usec // 10_000] = (m.x, m.y, m.z)
        elif m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "m_hat":
            m_seen[m.time_boot_ms // 10] = m.value
    # (every SIGNALS_EVERY-th step by default, from step 3 for UAV 3; every step in controller_<i>.npz)
    ks = list(range(3, 50, SIGNALS_EVERY))
    assert SIGNALS_EVERY > 1 and sorted(s_seen) == ks and sorted(m_seen) == ks
    assert np.array_equal(np.array([s_seen[k] for k in ks]), ctl["s"][ks].astype(np.float32))
    assert np.array_equal(np.array([m_seen[k] for k in ks]), ctl["m_hat"][ks].astype(np.float32))
    # the controller has its own identity (its vehicle's sysid, companion computer 191), 1 Hz HEARTBEAT
    mlog = mavutil.mavlink_connection(str(out / "vehicles" / "vehicle_3.tlog"))
    beats = []
    while (m := mlog.recv_match(type="HEARTBEAT")) is not None:
        if m.get_srcComponent() == 191:
            beats.append(m.get_srcSystem())
    assert beats and set(beats) == {4}
    # a leader's tlog: its trajectory as LOCAL_POSITION_NED of system 11
    lead = np.load(out / "signals" / "leader_10.npz")
    mlog = mavutil.mavlink_connection(str(out / "vehicles" / "vehicle_10.tlog"))
    lpn = {}
    while (m := mlog.recv_match(type="LOCAL_POSITION_NED")) is not None:
        assert m.get_srcSystem() == 11
        lpn[m.time_boot_ms // 10] = (m.x, m.y, -m.z)
    assert sorted(lpn) == list(range(51))
    assert np.array_equal(np.array([lpn[k] for k in range(51)]), lead["x"].astype(np.float32))
    # pymavlink's mavflighttime reads a follower's tlog (GPS_RAW_INT) and reports its flight time
    tool = subprocess.run(
        [
            sys.executable,
            "-m",
            "pymavlink.tools.mavflighttime",
            "--groundspeed",
            "0.01",
            str(out / "vehicles" / "vehicle_3.tlog"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert tool.returncode == 0 and "In air at" in tool.stdout and "Total time in air" in tool.stdout, tool.stdout


@pytest.mark.slow
def test_fmu_plant_run_matches_sim_with_the_fmu(tmp_path, port_block):
    sc = _isolate(apply_overrides(swarm_scenario(3, 1, duration=0.5), switching="boundary"), port_block)
    run = run_distributed(sc, tmp_path, RunOptions(plant="fmu"), plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    with open_plant("fmu", sc) as plant:
        ref = simulate(sc, plant=plant, wire="mavlink")
    assert _agree(run.result, ref) <= TOL


@pytest.mark.parametrize("kind", ["acceleration", "attitude"])
@pytest.mark.slow
def test_interoperable_setpoint_kinds_match_the_simulation(tmp_path, port_block, kind):
    sc = _isolate(apply_overrides(swarm_scenario(2, 1, duration=0.5), switching="boundary"), port_block)
    sc = with_fields(sc, controller={"setpoint": kind})
    run = run_distributed(sc, tmp_path, plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    assert _agree(run.result, simulate(sc, wire="mavlink")) <= TOL


@pytest.mark.slow
def test_delays_change_the_run_and_each_matches_its_simulation(tmp_path, port_block):
    results = {}
    for tau in (0.08, 0.2, 0.085):  # 0.085 s: not a whole number of steps, interpolated
        sc = _isolate(apply_overrides(swarm_scenario(3, 1, duration=1.0), switching="boundary", delay=tau), port_block)
        run = run_distributed(sc, tmp_path / f"tau{tau}", plots=False, csv=False)
        assert run.supervision.status == "completed", run.supervision.message
        ref = simulate(sc, wire="mavlink")
        assert _agree(run.result, ref) <= TOL, f"tau={tau}"
        results[tau] = run.result.x
    assert np.max(np.abs(results[0.08] - results[0.2])) > 1e-4
    assert np.max(np.abs(results[0.08] - results[0.085])) > 1e-7


def _pid_of(fragment: str, marker: str, timeout: float, box: dict) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if "run" in box:
            raise AssertionError(f"the run ended before the kill: {box['run'].supervision.message}")
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                cmd = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if fragment in cmd and marker in cmd:
                return int(d)
        time.sleep(0.05)
    raise AssertionError(f"no process with {fragment!r}")


def _tlog_parses_to_the_end(path: Path) -> int:
    mlog = mavutil.mavlink_connection(str(path))
    n = bad = 0
    while True:
        m = mlog.recv_msg()
        if m is None:
            break
        n += 1
        bad += m.get_type() == "BAD_DATA"
    assert bad == 0, f"{path.name}: {bad} bad records"
    assert mlog.f.tell() == path.stat().st_size, f"{path.name}: stopped before its end"
    return n


@pytest.mark.slow
def test_sigkilled_controller_is_detected_and_logs_stay_complete(tmp_path, port_block):
    sc = _isolate(
        apply_overrides(swarm_scenario(3, 1, duration=20.0), switching="boundary"), port_block, setpoint_timeout=1.0
    )
    box = {}
    th = threading.Thread(target=lambda: box.update(run=run_distributed(sc, tmp_path, plots=False, csv=False)))
    th.start()
    try:
        pid = _pid_of("controller --id 1 ", str(tmp_path), 120, box)
        tlog = tmp_path / "vehicles" / "vehicle_1.tlog"
        deadline = time.monotonic() + 120
        while (not tlog.exists() or tlog.stat().st_size < 30_000) and time.monotonic() < deadline:
            assert "run" not in box, f"the run ended before the kill: {box['run'].supervision.message}"
            time.sleep(0.05)
        killed_at = time.time()
        os.kill(pid, 9)
    finally:
        th.join(180)
    run = box["run"]
    s = run.supervision
    assert s.status == "process_lost"
    assert s.message.startswith("controller 1 (pid") and "SIGKILL" in s.message
    lost = next(o for o in s.outcomes if o.name == "controller 1")
    # liveliness (zenoh's DELETE) and the exit poll race for it; on a loaded machine the poll can
    # win. Either way the loss is the SIGKILL, seen promptly
    assert lost.detected_by in ("liveliness", "exit") and lost.returncode == -9
    # liveliness reports a SIGKILL in milliseconds on an idle machine (SPEC 7); the bound is for a
    # loaded one and still far below the lease (10 s) and the exit poll it must beat
    delay = lost.detected_at - killed_at
    print(f"controller loss detected {delay * 1e3:.1f} ms after SIGKILL")
    assert delay < 2.0, f"detected {delay:.3f} s after the kill"
    veh = np.load(tmp_path / "vehicles" / "vehicle_1.npz")
    assert veh["failsafe"].any(), "vehicle 1 never entered failsafe"
    assert not veh["failsafe"][:10].any()
    for i in sc.follower_ids:
        assert _tlog_parses_to_the_end(tmp_path / "vehicles" / f"vehicle_{i}.tlog") > 100
    info = json.loads((tmp_path / "processes.json").read_text())
    assert info["status"] == "process_lost" and "controller 1" in info["lost"]
    tail = next(p["log_tail"] for p in info["processes"] if p["name"] == "controller 1")
    assert tail and tail == log_tail(lost.log)  # its last log lines, kept for the terminal
    assert run.result is not None and run.result.status.value == "process_lost"


def _procs_with(marker: str) -> list[int]:
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if marker in Path(f"/proc/{d}/cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(d))
            except OSError:
                pass
    return pids


@pytest.mark.slow
def test_ctrl_c_on_the_launcher_ends_every_child_and_closes_every_log(tmp_path, port_block):
    out = tmp_path / "run"
    sc_dir = tmp_path / "sc"
    sc_dir.mkdir()
    sc = _isolate(swarm_scenario(3, 1, duration=60.0), port_block)
    path = sc_dir / "swarm.toml"
    path.write_text(dump_scenario_toml(sc))
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fomuav_link", "run", str(path), "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        tlog = out / "vehicles" / "vehicle_2.tlog"
        deadline = time.monotonic() + 120
        while (not tlog.exists() or tlog.stat().st_size < 20_000) and time.monotonic() < deadline:
            assert launcher.poll() is None, launcher.stdout.read()
            time.sleep(0.05)
        children = set(_procs_with(str(out))) - {launcher.pid}
        assert len(children) == 5  # emulator, leader, three controllers
        launcher.send_signal(2)  # what a terminal's Ctrl-C sends to the foreground launcher
        text, _ = launcher.communicate(timeout=60)
    finally:
        if launcher.poll() is None:
            launcher.send_signal(2)
            try:
                launcher.wait(30)
            except subprocess.TimeoutExpired:
                launcher.kill()
        for pid in _procs_with(str(out)):  # only this test's processes carry its tmp path
            os.kill(pid, 9)
    assert launcher.returncode == 130, text
    assert "interrupted by SIGINT" in text
    assert _procs_with(str(out)) == []
    info = json.loads((out / "processes.json").read_text())
    assert info["status"] == "interrupted"
    assert {p["status"] for p in info["processes"] if p["name"].startswith("controller")} == {"exit status 130"}
    for i in sc.follower_ids:
        assert _tlog_parses_to_the_end(out / "vehicles" / f"vehicle_{i}.tlog") > 100
        assert (out / "vehicles" / f"vehicle_{i}.npz").exists() and (out / "signals" / f"controller_{i}.npz").exists()
    assert (out / "report.md").exists()


@pytest.mark.slow
def test_continue_policy_runs_on_after_a_loss_with_the_neighbour_held(tmp_path, port_block):
    sc = _isolate(
        apply_overrides(swarm_scenario(3, 1, duration=4.0), switching="boundary"),
        port_block,
        setpoint_timeout=1.0,
        on_process_loss="continue",
    )
    box = {}
    th = threading.Thread(target=lambda: box.update(run=run_distributed(sc, tmp_path, plots=False, csv=False)))
    th.start()
    try:
        pid = _pid_of("controller --id 2 ", str(tmp_path), 120, box)
        tlog = tmp_path / "vehicles" / "vehicle_2.tlog"
        deadline = time.monotonic() + 120
        while (not tlog.exists() or tlog.stat().st_size < 30_000) and time.monotonic() < deadline:
            assert "run" not in box, f"the run ended before the kill: {box['run'].supervision.message}"
            time.sleep(0.05)
        os.kill(pid, 9)
    finally:
        th.join(180)
    s = box["run"].supervision
    assert s.status == "process_lost" and s.message.startswith("continued after losing controller 2")
    stats = box["run"].info["statistics"]
    assert stats["followers"][1]["status"] == "completed"
    assert stats["followers"][1]["late_neighbour_samples"] > 0  # it held uav 2's last state
    assert stats["vehicles"][1]["steps_done"] == sc.clock.steps
    assert stats["vehicles"][2]["failsafe_steps"] > 0 and stats["vehicles"][0]["failsafe_steps"] == 0


@pytest.mark.slow
def test_integer_order_alpha_1_runs_distributed_bit_identical_to_the_simulator(tmp_path, port_block):
    sc = apply_overrides(swarm_scenario(2, 1, duration=0.5), switching="boundary")
    sc = _isolate(with_fields(sc, model={"alpha": 1.0}), port_block)
    run = run_distributed(sc, tmp_path, plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    ref = simulate(sc, wire="mavlink")
    assert _agree(run.result, ref) <= TOL
    assert np.max(np.abs(run.result.m_hat - ref.m_hat)) <= 1e-9
