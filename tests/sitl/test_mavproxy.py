"""MAVProxy (a real ground station, run as a subprocess with its console on a pipe) against
``fomuav sitl --id 0 --clock realtime`` on PX4's ports: ``--master=udpin:127.0.0.1:14550``,
``param fetch`` gets every parameter, ``param set FOM_PAYLOAD`` changes the plant's true mass at
the next step, ``wp list`` is answered, ``arm throttle`` / ``takeoff`` / ``long NAV_LAND`` fly.

(MAVProxy 1.8's ``mode LAND`` passes PX4's mode tuple where a float is expected and fails before
sending anything, for PX4 too; ``long NAV_LAND`` is the MAVLink command it would send.)"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest
from mavclient import spawn_sitl, stop

MAVPROXY = shutil.which("mavproxy.py") or os.path.join(os.path.dirname(os.sys.executable), "mavproxy.py")


class Console:
    """MAVProxy's console through a pipe: ``send(line)``, ``expect(text, timeout)``."""

    def __init__(self, argv: list[str], cwd):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=cwd, env=env
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            self._q.put(line)

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, text: str, timeout: float) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self._q.get(timeout=0.1)
            except queue.Empty:
                continue
            if text in line:
                return line
        raise AssertionError(f"MAVProxy: no {text!r} within {timeout} s; last lines:\n{''.join(self.lines[-20:])}")

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.mark.slow
def test_mavproxy_params_waypoints_and_a_flight(default_ports, tmp_path):
    if not os.path.exists(MAVPROXY):
        pytest.skip("MAVProxy (test extra) is not installed")
    logs = tmp_path / "logs"
    proc = spawn_sitl(["--id", "0", "--clock", "realtime"], logs)
    mp = Console([MAVPROXY, "--master=udpin:127.0.0.1:14550", f"--state-basedir={tmp_path}"], tmp_path)
    try:
        mp.expect("Detected vehicle 1:1", 20)
        mp.send("param fetch")
        got = int(mp.expect("Received", 20).split()[1])
        mp.send("param set FOM_PAYLOAD 0.6")
        # MAVProxy prints nothing on a set and nothing when the echo arrives: poll its cache (a
        # console that announces nothing has no event to wait on), 0.2 s apart, for 15 s
        end = time.monotonic() + 15.0
        while True:
            mp.send("param show FOM_PAYLOAD")
            if "0.6000000" in mp.expect("FOM_PAYLOAD ", 5):
                break
            assert time.monotonic() < end, "FOM_PAYLOAD never read back as 0.6"
            time.sleep(0.2)
        mp.send("wp list")
        mp.expect("Requesting 0 waypoints", 10)
        mp.send("arm throttle")
        mp.expect("COMPONENT_ARM_DISARM: ACCEPTED", 10)
        mp.send("takeoff 2.5")
        mp.expect("NAV_TAKEOFF: ACCEPTED", 5)
        mp.expect("Takeoff done", 20)
        mp.send("long NAV_LAND")
        mp.expect("NAV_LAND: ACCEPTED", 5)
        mp.expect("Disarmed by landing", 30)
        assert not any("fence breach" in line.lower() for line in mp.lines)
    finally:
        mp.close()
        rc, err = stop(proc)
    assert rc == 0, err
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert got == s["param_count"]  # every parameter
    d = np.load(logs / "vehicle_0.npz")
    (i,) = [j for j, name in enumerate(d["param_name"]) if name == "FOM_PAYLOAD"]
    k = int(d["param_k"][i])
    assert d["m_true"][k + 1] == pytest.approx(1.5 + 0.6) and d["m_true"][k] != pytest.approx(1.5 + 0.6)
    assert d["x"][-1, 2] == 0.0 and not d["armed"][-1]
