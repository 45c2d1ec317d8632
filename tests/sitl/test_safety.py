"""Signing, failsafe and SIGKILL against real vehicle processes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from fomuav_link.sitl.telemetry import CUSTOM_MODE_FAILSAFE, CUSTOM_MODE_OFFBOARD
from mavclient import Client, stop
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.scenario import dump_scenario_toml, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport.tlog import read_tlog

KEY = bytes(range(100, 132))
FORCE_SET = 512


def _setpoint(client: Client, k: int, fz: float = -20.0):
    return client.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, FORCE_SET, *[0.0] * 6, 0.0, 0.0, fz, 0, 0)


def _step(client: Client, k: int):
    client.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10 * k)
    client.send(_setpoint(client, k))


def test_signing_refuses_unsigned_and_forged_accepts_signed(vehicles):
    proc, base, logs = vehicles.start("0", "--signing-key", KEY.hex(), "--steps", "10")
    with (
        Client(base, key=KEY) as good,
        Client(base, sysid=246) as plain,
        Client(base, sysid=247, key=bytes(32)) as forged,
    ):
        good.connect()
        for c in (plain, forged):  # HEARTBEAT and an arm command each: never answered
            c.send(c.mav.heartbeat_encode(6, 8, 0, 0, 0))
            c.send(c.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        good.arm(1)
        _step(good, 0)
        good.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10)
        plain.send(_setpoint(plain, 1))  # unsigned setpoint for the current step: refused
        forged.send(_setpoint(forged, 1))
        good.command(1, 512, 0.0)  # round trip: the two above have been processed
        time.sleep(0.3)  # a re-send period: the step must not have advanced
        good.poll(0.0)
        assert max(m.time_boot_ms for m in good.received if m.get_type() == "LOCAL_POSITION_NED") == 10
        for k in range(1, 10):
            _step(good, k)
        good.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 100)
        assert plain.poll(0.2) == [] and forged.poll(0.0) == []  # never became peers
        assert all(m.get_signed() for m in good.received)
        assert good.mav.signing.goodsig_count == len(good.received) and good.mav.signing.badsig_count == 0
    rc, err = stop(proc)
    assert rc == 0, err
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["rejected"] == {"unsigned": 3, "bad_signature": 3} and s["signing"] is True
    assert s["steps_done"] == 10 and s["setpoints_accepted"] == 10 and s["commands"]["arm_disarm"] == 1


@pytest.mark.slow
def test_failsafe_within_timeout_and_resume(vehicles, tmp_path):
    d = scenario_to_dict(load_scenario("example2"))
    d["sitl"]["lockstep_timeout"] = 0.5  # wall-clock failsafe of lockstep (default 5 s); dt 10 ms
    scenario = tmp_path / "fast_failsafe.toml"
    scenario.write_text(dump_scenario_toml(parse_scenario(d)))
    proc, base, logs = vehicles.start("0", "--steps", "400", "--scenario", str(scenario))
    with Client(base) as c:
        c.connect()
        c.arm(1)
        for k in range(10):
            _step(c, k)
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 100)
        t_step = time.monotonic()  # step 10 began no later than this; we stay silent
        hb = c.wait_for("HEARTBEAT", lambda m: m.custom_mode == CUSTOM_MODE_FAILSAFE, timeout=3.0)
        waited = time.monotonic() - t_step
        assert hb.system_status == 5 and hb.base_mode & 128  # CRITICAL, still armed
        assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("failsafe") for m in c.received)
        # timeout + one step, plus scheduling slack on a loaded 2-core machine
        assert 0.5 - 0.05 <= waited <= 0.5 + 0.01 + 0.15, waited
        # failsafe no longer holds the barrier: time runs at the wall-clock rate; a valid setpoint
        # for the current step resumes control
        resumed = False
        end = time.monotonic() + 5.0
        while not resumed and time.monotonic() < end:
            batch = c.poll(0.05)
            resumed = any(m.get_type() == "HEARTBEAT" and m.custom_mode == CUSTOM_MODE_OFFBOARD for m in batch)
            stamps = [m.time_boot_ms for m in batch if m.get_type() == "LOCAL_POSITION_NED"]
            if stamps and not resumed:
                c.send(_setpoint(c, max(stamps) // 10))
        assert resumed
        time.sleep(0.3)  # the vehicle now waits for us again (and re-sends its step)
        c.poll(0.0)
        k_now = max(m.time_boot_ms for m in c.received if m.get_type() == "LOCAL_POSITION_NED") // 10
        for k in range(k_now, k_now + 4):
            _step(c, k)
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10 * (k_now + 4))
    rc, err = stop(proc)
    assert rc == 0, err
    d = np.load(logs / "vehicle_0.npz")
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["failsafe_entries"] == 1 and s["steps_done"] == k_now + 4
    fs = d["failsafe"]
    k_res = 10 + int(np.argmin(fs[10:]))  # first step controlled again
    assert k_res > 10 and not fs[:10].any() and fs[10:k_res].all() and not fs[k_res:].any()
    assert s["failsafe_steps"] == k_res - 10
    # the failsafe is HOLD: the onboard autopilot holds the position where the stream stopped
    assert np.abs(d["x"][10 : k_res + 1] - d["x"][10]).max() < 0.05
    assert not np.array_equal(d["u_c"][10], d["u_c"][9])  # its own force, not the lost setpoint
    np.testing.assert_array_equal(d["u_c"][k_res:, 2], 20.0)
    np.testing.assert_array_equal(d["u_c"][:10, 2], 20.0)


def test_sigkill_leaves_a_log_that_parses_to_its_last_record(vehicles):
    proc, base, logs = vehicles.start("0", "--steps", "1000")
    with Client(base) as c:
        c.connect()
        c.arm(1)
        for k in range(30):
            _step(c, k)
        proc.send_signal(signal.SIGKILL)  # while it is stepping
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    log = read_tlog(logs / "vehicle_0.tlog")
    assert len(log.records) > 100 and log.trailing_bytes == 0  # os.write per record: nothing torn
    for r in log.records:
        (frame,), err = codec.split_frames(r.packet)
        assert err is None and codec.crc_ok(frame, mavlink2.mavlink_map[frame.msg_id].crc_extra)
    n_setpoints = sum(1 for r in log.records if codec.split_frames(r.packet)[0][0].msg_id == 84)
    assert n_setpoints >= 29
    dump = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(logs / "vehicle_0.tlog")],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert len(dump.stdout.splitlines()) == len(log.records)
