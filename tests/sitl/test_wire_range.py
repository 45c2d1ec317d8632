"""Every telemetry field inside its wire range; a vehicle beyond what telemetry can carry ends
its emulator as ``diverged`` (exit 1, one line, logs written), never a struct.error; empty
frames refused before they reach the tlog."""

from __future__ import annotations

import json
import time

from fomuav_link.sitl.telemetry import WIRE_RANGE_M, global_position
from mavclient import Client, stop
from pymavlink.dialects.v20 import common as mavlink2
from sitl_scenarios import clean_scenario_dict

from fomuav_link.scenario import dump_scenario_toml, parse_scenario
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.tlog import TlogWriter, read_tlog
from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET


def test_global_position_fields_always_fit_their_wire_types():
    mav = mavlink2.MAVLink(None, 1, 1)
    for x in ([0, 0, -2.2e9], [1e12, -1e12, 1e12], [-3e7, 4e7, 0.0]):
        for home in ((47.4, 8.5, 488.0), (89.9, 179.9, 0.0), (-90.0, -180.0, 9000.0)):
            f = global_position(x, [1e9, -1e9, 1e9], home)
            assert -900_000_000 <= f[0] <= 900_000_000 and -1_800_000_000 <= f[1] <= 1_800_000_000
            mav.global_position_int_encode(0, *f, 65535).pack(mav)  # no struct.error


def test_a_vehicle_beyond_the_wire_range_ends_diverged_not_crashed(vehicles, tmp_path):
    d = clean_scenario_dict()
    f = d["followers"][0]
    f["x0"] = [WIRE_RANGE_M - 100.0, 0.0, 1.0]  # 100 m inside, flying north at 10 km/s^a
    f["v0"] = [1e4, 0.0, 0.0]
    d["sitl"]["ground"] = False
    path = tmp_path / "far.toml"
    path.write_text(dump_scenario_toml(parse_scenario(d)))
    proc, base, logs = vehicles.start("0", "--scenario", str(path), "--steps", "100")
    with Client(base) as c:
        c.connect()
        c.arm(1)
        k, diverged, deadline = 0, False, time.monotonic() + 30
        while not diverged and time.monotonic() < deadline:  # zero force until the vehicle says so
            for m in c.poll(0.5):
                if m.get_type() == "STATUSTEXT" and "diverged" in m.text:
                    diverged = True
                elif m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms == 10 * k:
                    c.send(c.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, FORCE_SET, *[0.0] * 9, 0, 0))
                    k += 1
        assert diverged and 0 < k < 100, k
        proc.wait(10)
    rc, err = stop(proc)
    assert rc == 1, err
    assert "Traceback" not in err and "struct.error" not in err
    assert "left the range telemetry can carry" in err
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["status"] == "diverged" and "vehicle 0 left the range" in s["message"]
    assert read_tlog(logs / "vehicle_0.tlog").trailing_bytes == 0


def test_empty_frames_are_refused_before_the_tlog(tmp_path):
    ep = MavlinkEndpoint(1, tlog=TlogWriter(tmp_path / "v.tlog"))
    mav = mavlink2.MAVLink(None, 9, 9)
    good = bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
    empty_v1 = bytes([0xFE, 0, 0, 9, 9, 0, 0, 0])  # MAVLink 1 header, no payload, a checksum
    empty_v2 = bytes([0xFD, 0, 0, 0, 1, 9, 9, 0, 0, 0, 0, 0])
    with ep:
        assert [r.name for r in ep.feed(empty_v1 + good, ("127.0.0.1", 9))] == ["HEARTBEAT"]
        ep.feed(empty_v2, ("127.0.0.1", 9))
        ep.feed(good, ("127.0.0.1", 9))
    assert ep.rejected["empty_payload"] == 2
    log = read_tlog(tmp_path / "v.tlog")
    assert log.trailing_bytes == 0 and all(len(r.packet) > 12 for r in log.records)
