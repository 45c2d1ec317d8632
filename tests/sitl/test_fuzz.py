"""Fuzz a real vehicle process with >= 10,000 random and mutated datagrams.

Each datagram is built to fall in exactly one category, so the vehicle's final counters must equal
what was sent, category by category; the process must survive and still be controllable after.
"""

from __future__ import annotations

import json
import math
import random
from collections import Counter

import numpy as np
from mavclient import Client, stop
from pymavlink.dialects.v20 import common as mavlink2
from sitl_scenarios import clean_scenario_dict

from fomuav_link.scenario import dump_scenario_toml, parse_scenario
from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET

N_DATAGRAMS = 10_400
BATCH = 100


def _valid_frames(mav, rng: random.Random) -> bytes:
    """A valid frame of a message the vehicle knows (used as the base of the mutations)."""
    choice = rng.randrange(4)
    if choice == 0:
        msg = mav.heartbeat_encode(6, 8, 0, rng.randrange(2**32), 0)
    elif choice == 1:
        msg = mav.set_position_target_local_ned_encode(0, 1, 1, 1, FORCE_SET, *[rng.uniform(-9, 9) for _ in range(11)])
    elif choice == 2:
        msg = mav.command_long_encode(1, 1, 400, 0, *[rng.uniform(-1, 1) for _ in range(7)])
    else:
        msg = mav.local_position_ned_encode(rng.randrange(2**32), *[rng.uniform(-9, 9) for _ in range(6)])
    return _pack(mav, msg)


def _pack(mav, msg) -> bytes:
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return buf


def _spt(mav, ms=0, target=1, mask=FORCE_SET, a=(0.0, 0.0, -20.0)):
    return _pack(mav, mav.set_position_target_local_ned_encode(ms, target, 1, 1, mask, 0, 0, 0, 0, 0, 0, *a, 0, 0))


def make_datagram(category: str, mav, rng: random.Random) -> bytes:
    """One datagram of ``category`` (the reason the vehicle must count it under)."""
    if category == "malformed":
        first = rng.choice([b for b in range(256) if b not in (0xFD, 0xFE)])
        return bytes([first]) + rng.randbytes(rng.randrange(0, 300))
    if category == "truncated":
        frame = _valid_frames(mav, rng)
        return frame[: rng.randrange(1, len(frame))]
    if category == "bad_crc":
        frame = bytearray(_valid_frames(mav, rng))
        pos = rng.randrange(10, len(frame))  # payload or checksum, never the header
        frame[pos] ^= 1 << rng.randrange(8)
        return bytes(frame)
    if category == "incompatible_flags":
        frame = bytearray(_valid_frames(mav, rng))
        frame[2] = rng.choice([f for f in range(2, 256)])
        return bytes(frame)
    if category == "unknown_message":
        while True:
            mid = rng.randrange(2**24)
            if mid not in mavlink2.mavlink_map:
                break
        payload = rng.randbytes(rng.randrange(1, 200))
        return (
            bytes([0xFD, len(payload), 0, 0, 0, 245, 190, mid & 0xFF, (mid >> 8) & 0xFF, mid >> 16])
            + payload
            + rng.randbytes(2)
        )
    if category == "wrong_target":
        if rng.random() < 0.5:
            return _spt(mav, target=rng.randrange(2, 256))
        return _pack(mav, mav.command_long_encode(rng.randrange(2, 256), 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    if category == "non_finite":
        bad = rng.choice([math.nan, math.inf, -math.inf])
        if rng.random() < 0.7:
            a = [0.0, 0.0, -20.0]
            a[rng.randrange(3)] = bad
            return _spt(mav, mask=rng.choice([FORCE_SET, 63 | 1024 | 2048]), a=tuple(a))  # force or acceleration
        if rng.random() < 0.5:
            q = [1.0, 0.0, 0.0, 0.0]
            q[rng.randrange(4)] = bad
            return _pack(mav, mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, 0.5))
        # commands we handle with a non-finite value where they need a number (param1; NaN in a
        # parameter a command does not use means "unused", as MAVLink says and MAVSDK sends)
        cmd = rng.choice([400, 511, 512, 176])
        params = [0.0] * 7
        params[0] = bad
        return _pack(mav, mav.command_long_encode(1, 1, cmd, 0, *params))
    if category == "out_of_range":
        r = rng.random()
        if r < 0.4:
            return _spt(mav, a=(rng.choice([-1, 1]) * rng.uniform(1.01e4, 1e30), 0.0, -20.0))
        if r < 0.7:
            return _spt(mav, mask=0, a=(0.0, 0.0, -rng.uniform(1e4, 1e30)))
        return _pack(mav, mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, rng.uniform(1.01, 1e6)))
    if category == "wrong_step":
        return _spt(mav, ms=10 * rng.randrange(1, 10_000))
    if category == "ignored":  # valid MAVLink the vehicle does not act on: counted, not refused
        return _pack(mav, mav.request_data_stream_encode(1, 1, 0, 4, 1))  # PX4 ignores it too
    raise AssertionError(category)


CATEGORIES = (
    "malformed",
    "truncated",
    "bad_crc",
    "incompatible_flags",
    "unknown_message",
    "wrong_target",
    "non_finite",
    "out_of_range",
    "wrong_step",
    "ignored",
)


def test_fuzz_counts_by_category_and_survives(tmp_path, vehicles):
    d = clean_scenario_dict()
    d["vehicle"]["setpoint_timeout"] = 120.0  # no failsafe while we fuzz step 0
    for f in d["followers"]:
        f["vehicle"]["setpoint_timeout"] = 120.0
    path = tmp_path / "fuzz.toml"
    path.write_text(dump_scenario_toml(parse_scenario(d)))
    proc, base, logs = vehicles.start("0", "--scenario", str(path), "--steps", "20")
    rng = random.Random(12345)
    sent: Counter[str] = Counter()
    with Client(base) as client:
        client.connect()
        client.arm(1)
        fuzz = client.mav  # same sender: the fuzz comes from a peer that also controls
        for _start in range(0, N_DATAGRAMS, BATCH):
            for _ in range(BATCH):
                cat = rng.choice(CATEGORIES)
                client.send_raw(make_datagram(cat, fuzz, rng))
                sent[cat] += 1
            # a command round trip: the vehicle has processed everything sent before it
            client.command(1, 512, 0.0)  # REQUEST_MESSAGE(HEARTBEAT)
            assert proc.poll() is None
        assert sum(sent.values()) >= 10_000
        # still controllable: 20 lockstep steps
        for k in range(20):
            client.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
            client.send(
                client.mav.set_position_target_local_ned_encode(
                    10 * k, 1, 1, 1, FORCE_SET, *[0.0] * 6, 0.0, 0.0, -30.0, 0, 0
                )
            )
        last = client.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 200)
        reports = [m for m in client.received if m.get_type() == "NAMED_VALUE_INT" and m.name == "rejected"]
        texts = [m.text for m in client.received if m.get_type() == "STATUSTEXT" and m.text.startswith("rejected")]
    rc, err = stop(proc)
    assert rc == 0, err
    summary = json.loads((logs / "vehicle_0_summary.json").read_text())
    expected = {c: n for c, n in sent.items() if c != "ignored"}
    assert summary["rejected"] == expected
    assert summary["ignored"].get("REQUEST_DATA_STREAM", 0) == sent["ignored"]
    assert summary["steps_done"] == 20 and summary["setpoints_accepted"] == 20
    data = np.load(logs / "vehicle_0.npz")
    assert data["x"][-1, 2] > data["x"][0, 2] and -last.z == np.float32(data["x"][-1, 2])
    assert reports and reports[-1].value > 0 and texts
