"""A plain pymavlink client for the SITL tests: pymavlink packs and parses, a UDP socket carries.

Deliberately independent of ``fomuav_link.transport`` (the code under test): messages are built
with pymavlink's ``*_encode`` and parsed with ``MAVLink.parse_buffer``.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from _ports import free_port_block as free_port_block  # re-exported for the sitl tests
from pymavlink.dialects.v20 import common as mavlink2

ROOT = Path(__file__).resolve().parents[2]


def spawn_sitl(args: list[str], log_dir: Path) -> subprocess.Popen:
    """Start ``fomuav sitl ARGS --log-dir LOG_DIR`` as a child process."""
    cmd = [sys.executable, "-m", "fomuav_link", "sitl", *args, "--log-dir", str(log_dir)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 10.0) -> tuple[int, str]:
    """Send ``sig``, wait, return (exit code, stderr)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err.decode(errors="replace")


class Client:
    """A ground-station-like client of one vehicle on ``127.0.0.1:port``."""

    def __init__(self, port: int, sysid: int = 245, compid: int = 190, key: bytes | None = None, host="127.0.0.1"):
        self.vehicle = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.mav = mavlink2.MAVLink(None, sysid, compid)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100000)
        self.sent: list = []  # pymavlink messages sent, in order
        self.received: list = []  # pymavlink messages received, in order
        self.raw_in: list[bytes] = []

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def send(self, msg) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, self.vehicle)
        self.sent.append(msg)
        return buf

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def poll(self, timeout: float) -> list:
        """Messages received within ``timeout`` s (returns as soon as something came)."""
        out = []
        r, _, _ = select.select([self.sock], [], [], timeout)
        while r:
            data, _ = self.sock.recvfrom(65535)
            self.raw_in.append(data)
            msgs = self.mav.parse_buffer(data) or []
            for m in msgs:
                if m.get_type() != "BAD_DATA":
                    self.received.append(m)
                    out.append(m)
            r, _, _ = select.select([self.sock], [], [], 0)
        return out

    def wait_for(self, mtype: str, pred=lambda m: True, timeout: float = 5.0):
        """The first received message of type ``mtype`` satisfying ``pred`` (AssertionError on timeout)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self.poll(max(0.0, end - time.monotonic())):
                if m.get_type() == mtype and pred(m):
                    return m
        raise AssertionError(f"no {mtype} within {timeout} s")

    def connect(self, timeout: float = 10.0):
        """Say HEARTBEAT until the vehicle answers with its HEARTBEAT."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))  # GCS, invalid autopilot
            try:
                return self.wait_for("HEARTBEAT", timeout=0.2)
            except AssertionError:
                pass
        raise AssertionError(f"vehicle on port {self.vehicle[1]} did not answer within {timeout} s")

    def command(self, target: int, command: int, *params, timeout: float = 5.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(target, 1, command, 0, *p))
        return self.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout)

    def arm(self, target: int):
        ack = self.command(target, 400, 1.0)
        assert ack.result == 0, ack
        return ack


def wait_until(pred, timeout: float, what: str):
    """Poll ``pred()`` every 50 ms until it is truthy (returned) or ``timeout`` s pass (AssertionError
    naming ``what``): for clients with their own threads (MAVSDK), whose state we can only read."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"no {what} within {timeout} s")
