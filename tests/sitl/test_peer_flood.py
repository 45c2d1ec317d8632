"""Bounded work per peer: 5,000 spoofed addresses that each send one HEARTBEAT to a vehicle keep
its lockstep step cost within 2x of the cost with no other peer (measured side by side in one
run: CPU time of the vehicle process per step, and wall time); its counters stay bounded."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest
from mavclient import Client, stop
from pymavlink.dialects.v20 import common as mavlink2
from sitl_scenarios import clean_scenario_dict

from fomuav_link.scenario import dump_scenario_toml, parse_scenario
from fomuav_link.transport.mavlink_endpoint import MAX_TRACKED
from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET

N_SPOOFED = 5000
STEPS = 1500


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime + stime, clock ticks of 10 ms


def _steps(c: Client, k0: int, n: int) -> None:
    for k in range(k0, k0 + n):
        c.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
        c.send(c.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, FORCE_SET, *[0.0] * 6, 0, 0, -20.0, 0, 0))


def _spoof(port: int, n: int) -> None:
    mav = mavlink2.MAVLink(None, 200, 1)
    hb = bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
    for start in range(0, n, 1000):
        socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(min(1000, n - start))]
        try:
            for s in socks:
                s.bind(("127.0.0.1", 0))
                s.sendto(hb, ("127.0.0.1", port))
        finally:
            for s in socks:
                s.close()


@pytest.mark.slow
def test_five_thousand_spoofed_peers_keep_the_step_cost_within_2x(vehicles, tmp_path):
    d = clean_scenario_dict()
    d["sitl"]["lockstep_timeout"] = 60.0  # creating 5,000 sockets may take seconds here: no failsafe
    scenario = tmp_path / "flood.toml"
    scenario.write_text(dump_scenario_toml(parse_scenario(d)))
    proc, base, logs = vehicles.start("0", "--steps", str(3 * STEPS + 10), "--scenario", str(scenario))
    with Client(base) as c:
        c.connect()
        c.arm(1)
        _steps(c, 0, 100)  # warm up
        t0, cpu0 = time.monotonic(), _cpu_s(proc.pid)
        _steps(c, 100, STEPS)
        quiet_wall, quiet_cpu = time.monotonic() - t0, _cpu_s(proc.pid) - cpu0
        _spoof(base, N_SPOOFED)
        _steps(c, 100 + STEPS, 50)  # the flood has been read
        t0, cpu0 = time.monotonic(), _cpu_s(proc.pid)
        _steps(c, 150 + STEPS, STEPS)
        flood_wall, flood_cpu = time.monotonic() - t0, _cpu_s(proc.pid) - cpu0
    rc, err = stop(proc)
    assert rc == 0, err
    print(
        f"vehicle step cost, {N_SPOOFED} spoofed peers vs none: CPU {1e3 * flood_cpu / STEPS:.3f} vs "
        f"{1e3 * quiet_cpu / STEPS:.3f} ms ({flood_cpu / max(quiet_cpu, 0.01):.2f}x), wall "
        f"{1e3 * flood_wall / STEPS:.3f} vs {1e3 * quiet_wall / STEPS:.3f} ms ({flood_wall / quiet_wall:.2f}x)"
    )
    assert flood_cpu <= 2.0 * max(quiet_cpu, 0.05), (flood_cpu, quiet_cpu)
    assert flood_wall <= 2.0 * quiet_wall, (flood_wall, quiet_wall)
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    # (a burst of 5,000 datagrams can overflow the socket buffer on a loaded machine: most arrive)
    assert s["peers_refused"] >= N_SPOOFED // 2 and len(s["peers"]) <= MAX_TRACKED
    assert len(s["peer_messages"]) <= 64 and s["peer_messages_untracked"] > 0
    assert s["steps_done"] >= 1650
