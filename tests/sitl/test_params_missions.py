"""Parameters and missions over MAVLink with a plain pymavlink client: the PARAM protocol (list
with count and index, int32 bytewise, exact echo, refusals with the old value echoed), a live
plant parameter (the payload) taking effect at a defined lockstep step, and a 3-waypoint mission
uploaded with MISSION_ITEM_INT and flown in AUTO.MISSION."""

from __future__ import annotations

import json
import math
import struct
import time

import numpy as np
import pytest
from fomuav_link.sitl.telemetry import global_position
from mavclient import Client, stop
from sitl_scenarios import PAYLOAD

INT32, REAL32 = 6, 9


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _int_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


def _param_set(c: Client, name: str, value: float, kind: int = REAL32):
    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if kind == INT32 else value
    c.send(c.mav.param_set_encode(1, 1, name.encode(), wire, kind))
    return c.wait_for("PARAM_VALUE", lambda m: m.param_id == name)


def _step(c: Client, k: int):
    c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10 * k)
    c.send(c.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, 512 | 3583, *[0.0] * 6, 0.0, 0.0, -20.0, 0, 0))


@pytest.mark.slow
def test_parameter_protocol_and_a_live_payload_change(scenario_file, vehicles):
    proc, base, logs = vehicles.start("0", "--scenario", str(scenario_file), "--steps", "12")
    with Client(base) as c:
        c.connect()
        c.send(c.mav.param_request_list_encode(1, 1))
        values = {}
        first = c.wait_for("PARAM_VALUE")
        end = time.monotonic() + 5.0
        while len(values) < first.param_count and time.monotonic() < end:
            c.poll(0.1)
            values = {m.param_index: m for m in c.received if m.get_type() == "PARAM_VALUE"}
        count = next(iter(values.values())).param_count
        assert sorted(values) == list(range(count)) and all(m.param_count == count for m in values.values())
        by_name = {m.param_id: m for m in values.values()}
        assert {"MIS_TAKEOFF_ALT", "FOM_PAYLOAD", "FOM_G_X", "FOM_SAT_HI_Z", "COM_OF_LOSS_T"} <= set(by_name)
        sys_id = by_name["MAV_SYS_ID"]
        assert sys_id.param_type == INT32 and _int_bits(sys_id.param_value) == 1  # bytewise, as PX4
        assert by_name["FOM_PAYLOAD"].param_value == _f32(PAYLOAD)
        # read by name and by index
        c.send(c.mav.param_request_read_encode(1, 1, b"FOM_G_Y", -1))
        assert c.wait_for("PARAM_VALUE", lambda m: m.param_id == "FOM_G_Y").param_value == 1.0
        c.send(c.mav.param_request_read_encode(1, 1, b"", sys_id.param_index))
        assert c.wait_for("PARAM_VALUE", lambda m: m.param_index == sys_id.param_index).param_id == "MAV_SYS_ID"
        # refusals: out of bounds, wrong type, read-only -> the old value echoed; unknown -> no echo
        assert _param_set(c, "FOM_PAYLOAD", 50.0).param_value == _f32(PAYLOAD)
        assert _param_set(c, "FOM_PAYLOAD", 1, INT32).param_value == _f32(PAYLOAD)
        assert _int_bits(_param_set(c, "MAV_SYS_ID", 7, INT32).param_value) == 1
        c.send(c.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, REAL32))
        c.wait_for("STATUSTEXT", lambda m: "unknown parameter" in m.text)
        # accepted: the exact value echoed (MAVSDK compares bits); an int bytewise
        assert _param_set(c, "MIS_TAKEOFF_ALT", 3.3).param_value == _f32(3.3)
        assert _int_bits(_param_set(c, "SYS_AUTOCONFIG", 1, INT32).param_value) == 1
        c.arm(1)
        for k in range(5):
            _step(c, k)
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 50)
        # at step 5: the payload drops to 0.1 kg; the plant uses it from the step 5 -> 6 on
        assert _param_set(c, "FOM_PAYLOAD", 0.1).param_value == _f32(0.1)
        c.send(c.mav.set_position_target_local_ned_encode(50, 1, 1, 1, 512 | 3583, *[0.0] * 6, 0.0, 0.0, -20.0, 0, 0))
        for k in range(6, 12):
            _step(c, k)
        m_true = {
            m.time_boot_ms: m.value for m in c.received if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "m_true"
        }
    rc, err = stop(proc)
    assert rc == 0, err
    assert m_true[50] == _f32(1.5 + PAYLOAD) and m_true[60] == _f32(1.5 + 0.1)
    d = np.load(logs / "vehicle_0.npz")
    assert d["m_true"][5] == 1.5 + PAYLOAD and d["m_true"][6] == 1.5 + _f32(0.1)
    assert d["param_k"].tolist()[-1] == 5 and d["param_name"].tolist()[-1] == "FOM_PAYLOAD"
    s = json.loads((logs / "vehicle_0_summary.json").read_text())
    assert s["params_refused"] == {"param_bounds": 1, "param_type": 1, "param_read_only": 1, "param_unknown": 1}
    assert s["rejected"]["param_bounds"] == 1


def _item(c: Client, seq: int, cmd: int, lat: int, lon: int, alt: float):
    return c.mav.mission_item_int_encode(1, 1, seq, 6, cmd, int(seq == 0), 1, 0, 0, 0, math.nan, lat, lon, alt, 0)


@pytest.mark.slow
def test_a_three_waypoint_mission_is_flown_in_auto_mission(vehicles):
    # Example 2's vehicle (payload 0.3 -> 0.8 kg at 10 s, faults, disturbances), real time from boot
    proc, base, _logs = vehicles.start("0", "--clock", "realtime", "--start", "boot", "--duration", "60")
    with Client(base) as c:
        c.connect()
        c.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == 1, timeout=10)  # at rest on the ground
        lpn = c.wait_for("LOCAL_POSITION_NED")
        here = np.array([lpn.x, lpn.y, -lpn.z])
        home = (47.397742, 8.545594, 488.0)
        offsets = [(0.0, 0.0, 2.5), (3.0, 0.0, 2.5), (3.0, 3.0, 3.0), (0.0, 3.0, 2.5)]
        items = []
        for seq, (dn, de, alt) in enumerate(offsets):
            lat, lon, *_ = global_position(here + np.array([dn, de, 0.0]), np.zeros(3), home)
            items.append(_item(c, seq, 22 if seq == 0 else 16, lat, lon, alt))
        c.send(c.mav.mission_count_encode(1, 1, len(items), 0))
        while True:
            m = c.wait_for("MISSION_REQUEST_INT", timeout=3)
            c.send(items[m.seq])
            if m.seq == len(items) - 1:
                break
        assert c.wait_for("MISSION_ACK").type == 0
        # download: the same plan back
        c.send(c.mav.mission_request_list_encode(1, 1, 0))
        assert c.wait_for("MISSION_COUNT").count == len(items)
        c.send(c.mav.mission_request_int_encode(1, 1, 2, 0))
        got = c.wait_for("MISSION_ITEM_INT", lambda m: m.seq == 2)
        assert (got.x, got.y, got.z, got.command) == (items[2].x, items[2].y, items[2].z, 16)
        ack = c.command(1, 300, 0.0, math.nan)  # MISSION_START: AUTO.MISSION and arm
        assert ack.result == 0
        c.wait_for("HEARTBEAT", lambda m: m.custom_mode == (4 << 16 | 4 << 24) and m.base_mode & 128, timeout=3)
        end = time.monotonic() + 40.0
        reached: list[int] = []
        while len(reached) < len(items) and time.monotonic() < end:
            c.send(c.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))  # a GCS heartbeat keeps us a peer (bind mode)
            c.poll(0.5)
            reached = [m.seq for m in c.received if m.get_type() == "MISSION_ITEM_REACHED"]
        texts = [m.text for m in c.received if m.get_type() == "STATUSTEXT"]
        assert reached == [0, 1, 2, 3], (reached, texts, c.received[-1])
        c.wait_for("MISSION_CURRENT", lambda m: m.mission_state == 5, timeout=3)  # complete
        c.wait_for("HEARTBEAT", lambda m: m.custom_mode == (4 << 16 | 3 << 24), timeout=3)  # then HOLD
        last = c.wait_for("LOCAL_POSITION_NED")
    rc, err = stop(proc)
    assert rc == 0, err
    goal = here + np.array([0.0, 3.0, 2.5]) - np.array([0, 0, here[2]])
    assert np.linalg.norm(np.array([last.x, last.y, -last.z]) - goal) < 0.5
