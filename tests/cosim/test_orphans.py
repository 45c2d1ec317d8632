"""SIGKILL of the ``fomuav run`` launcher leaves no process and no bound port behind."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link.scenario import dump_scenario_toml


def _children_of(launcher: int) -> list[int]:
    """Every process started with ``--parent-pid <launcher>`` (the run's processes)."""
    mark = f"--parent-pid\0{launcher}\0".encode()
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if mark in Path(f"/proc/{d}/cmdline").read_bytes():
                    pids.append(int(d))
            except OSError:
                pass
    return pids


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie holds no socket


def _bound(port: int, kind: int) -> bool:
    """Some process holds the port (TCP: listens on it; connections left in TIME_WAIT by the
    kernel do not count, SO_REUSEADDR binds over them as any server would)."""
    with socket.socket(socket.AF_INET, kind) as s:
        if kind == socket.SOCK_STREAM:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
    return False


@pytest.mark.slow
def test_sigkill_of_the_launcher_leaves_no_orphan_and_frees_the_ports(tmp_path, port_block):
    sc = swarm_scenario(2, 1, duration=120.0)
    sitl_port, zenoh_port = port_block(3), port_block(4)
    sc = with_fields(sc, sitl={"base_port": sitl_port}, zenoh={"base_port": zenoh_port}, run={"start_timeout": 120.0})
    scenario = tmp_path / "sc.toml"
    scenario.write_text(dump_scenario_toml(sc))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "fomuav_link", "run", str(scenario), "--out", str(out), "--quiet", "--no-plots"]
    launcher = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        tlog = out / "vehicles" / "vehicle_1.tlog"
        deadline = time.monotonic() + 120
        while (not tlog.exists() or tlog.stat().st_size < 20_000) and time.monotonic() < deadline:
            assert launcher.poll() is None, "the run ended before the kill"
            time.sleep(0.05)
        children = _children_of(launcher.pid)
        assert len(children) == 4, children  # the emulator, 1 leader, 2 controllers
        assert _bound(sitl_port, socket.SOCK_DGRAM) and _bound(sitl_port + 1, socket.SOCK_DGRAM)
        os.kill(launcher.pid, signal.SIGKILL)
        killed = time.monotonic()
        launcher.wait(10)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    ports = [(sitl_port + i, socket.SOCK_DGRAM) for i in range(2)]
    ports += [(zenoh_port + i, socket.SOCK_STREAM) for i in range(4)]
    while time.monotonic() - killed < 5.0:
        left = [p for p in children if _running(p)]
        busy = [p for p, kind in ports if _bound(p, kind)]
        if not left and not busy:
            break
        time.sleep(0.05)
    took = time.monotonic() - killed
    print(f"launcher SIGKILL: processes gone and ports free after {took:.2f} s")
    for p in children:  # never leave them to the next test
        if _running(p):
            os.kill(p, signal.SIGKILL)
    assert not left, f"still running {took:.1f} s after the launcher's SIGKILL: {left}"
    assert not busy, f"ports still bound {took:.1f} s after the launcher's SIGKILL: {busy}"
    # they stopped the normal way (SIGTERM): the vehicles' logs were written
    assert (out / "vehicles" / "vehicle_1.npz").exists()
