"""Runs you can trust: attacks on a running ``fomuav run`` from another local process.

An attacker (a plain pymavlink socket, independent of the code under test) sends, while the run
steps, a spoofed DISARM, foreign force setpoints and a SET_MESSAGE_INTERVAL that mutes
LOCAL_POSITION_NED -- with the controller's own system/component id. Under the default signing
(a fresh key per run) everything is refused: the trajectory is bit-identical to the in-process
simulator's and the run still ends ``interfered``, naming the attacker's address and messages.
With ``--insecure`` the attack lands (the vehicle disarms) and the run ends ``interfered``, exit 1,
naming the peer and the messages.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fomuav_link.launch.run_cli import run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.scenario import apply_overrides, dump_scenario_toml
from fomuav_link.sim import simulate

pytestmark = pytest.mark.slow


class Attacker:
    """Spoofs vehicle ``target`` (sysid) on ``port`` with the controller's ids (255/190)."""

    def __init__(self, port: int, target: int):
        self.port, self.target = port, target
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink2.MAVLink(None, 255, 190)
        self.sent = 0
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"

    def _send(self, msg) -> None:
        self.sock.sendto(bytes(msg.pack(self.mav)), ("127.0.0.1", self.port))
        self.sent += 1

    def burst(self, k_guess: int) -> None:
        """Setpoints for a few steps around ``k_guess``, a telemetry mute, a disarm."""
        for k in range(k_guess, k_guess + 5):
            self._send(
                self.mav.set_position_target_local_ned_encode(
                    10 * k, self.target, 1, 1, 0xE3F, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0, 0
                )
            )
        self._send(self.mav.command_long_encode(self.target, 1, 511, 0, 32, -1, 0, 0, 0, 0, 0))
        self._send(self.mav.command_long_encode(self.target, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))

    def close(self) -> None:
        self.sock.close()


def _scenario(port_block, duration: float):
    sc = apply_overrides(swarm_scenario(2, 1, duration=duration), switching="boundary")
    return with_fields(
        sc,
        sitl={"base_port": port_block(3), "lockstep_timeout": 5.0},
        zenoh={"base_port": port_block(4)},
        run={"start_timeout": 120.0},
        vehicle={"setpoint_timeout": 5.0},
    )


def _wait_for_stepping(tlog: Path, done, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while (not tlog.exists() or tlog.stat().st_size < 20_000) and time.monotonic() < deadline:
        assert not done(), "the run ended before the attack"
        time.sleep(0.02)


def test_attacks_are_refused_under_default_signing_and_the_run_says_so(tmp_path, port_block):
    sc = _scenario(port_block, duration=4.0)
    box: dict = {}
    th = threading.Thread(target=lambda: box.update(run=run_distributed(sc, tmp_path, plots=False, csv=False)))
    th.start()
    atk = Attacker(sc.sitl.base_port + 1, target=2)
    try:
        _wait_for_stepping(tmp_path / "vehicles" / "vehicle_1.tlog", lambda: "run" in box)
        while th.is_alive() and atk.sent < 700:
            atk.burst(0)
            time.sleep(0.02)
    finally:
        th.join(180)
        atk.close()
    run = box["run"]
    s = run.supervision
    assert run.info["signing"] == "per-run key"
    assert not (tmp_path / ".signing_key").exists()  # the key file is gone after the run
    assert s.status == "interfered", s.message
    assert atk.address in s.message and "refused: unsigned" in s.message
    for kind in ("disarm", "set_message_interval", "SET_POSITION_TARGET_LOCAL_NED"):
        assert kind in s.message, (kind, s.message)
    # refused means refused: the run is the simulator's run, to the last bit
    ref = simulate(sc, wire="mavlink")
    assert run.result is not None and np.array_equal(run.result.x, ref.x)
    assert run.result.status.value == "interfered"
    summary = json.loads((tmp_path / "vehicles" / "vehicle_1_summary.json").read_text())
    assert summary["rejected"]["unsigned"] >= 100 and summary["commands"] == {"arm_disarm": 1}
    assert summary["peers_refused"] == 0 and len(summary["peer_messages"]) == 1  # only its controller
    untouched = json.loads((tmp_path / "vehicles" / "vehicle_0_summary.json").read_text())
    assert untouched["refused_from"] == []
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "interfered"


def test_insecure_run_with_a_spoofed_disarm_ends_interfered_naming_the_peer(tmp_path, port_block):
    sc = _scenario(port_block, duration=20.0)
    scenario = tmp_path / "sc.toml"
    scenario.write_text(dump_scenario_toml(sc))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "fomuav_link", "run", str(scenario), "--insecure", "--out", str(out), "--quiet"]
    cmd += ["--no-plots", "--no-csv"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    atk = Attacker(sc.sitl.base_port + 1, target=2)
    try:
        _wait_for_stepping(out / "vehicles" / "vehicle_1.tlog", lambda: proc.poll() is not None)
        atk.burst(0)
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
        atk.close()
    assert proc.returncode == 1, stdout + stderr
    assert "signing is OFF" in stderr
    assert "interfered" in stdout
    info = json.loads((out / "processes.json").read_text())
    assert info["status"] == "interfered"
    msg = info["message"]
    assert f"vehicle 1: {atk.address} (sysid 255, compid 190) sent" in msg, msg
    for kind in ("disarm x1", "set_message_interval x1", "SET_POSITION_TARGET_LOCAL_NED x5", "(accepted)"):
        assert kind in msg, (kind, msg)
    # what the controller saw, too: its vehicle disarmed under it
    assert "vehicle 1 disarmed at step" in msg
    seen = [e for e in info["interference"]["events"] if e["how"] == "seen by the controller"]
    assert seen and seen[0]["vehicle"] == 1
    summary = json.loads((out / "vehicles" / "vehicle_1_summary.json").read_text())
    assert summary["signing"] is False and summary["commands"]["arm_disarm"] == 2


def test_a_vehicle_beyond_the_wire_range_ends_the_run_diverged(tmp_path, port_block):
    from fomuav_link.sitl.telemetry import WIRE_RANGE_M

    from fomuav_link.scenario import parse_scenario, scenario_to_dict

    d = scenario_to_dict(_scenario(port_block, duration=2.0))
    d["followers"][1]["x0"] = [WIRE_RANGE_M - 50.0, 0.0, 1.0]  # 50 m inside, flying north fast
    d["followers"][1]["v0"] = [1e4, 0.0, 0.0]
    d["sitl"]["ground"] = False
    d["sitl"]["lockstep_timeout"] = 1.0  # the launcher's grace after the loss: quick
    run = run_distributed(parse_scenario(d), tmp_path, plots=False, csv=False)
    s = run.supervision
    assert s.status == "diverged", s.message
    assert s.message.startswith("vehicle 1 left the range telemetry can carry at step"), s.message
    assert json.loads((tmp_path / "processes.json").read_text())["status"] == "diverged"
