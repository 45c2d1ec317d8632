"""MAVLink 2 signing on the fast path: byte-identical to pymavlink, future stamps, per-sender
refusals, peer cap, and the signing key handed over in a private file."""

from __future__ import annotations

import os
import stat

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.errors import ConfigError
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport.mavlink_endpoint import (
    FUTURE_TOLERANCE_S,
    MAX_TRACKED,
    MavlinkEndpoint,
    signing_timestamp_now,
)
from fomuav_link.transport.signing import new_key, parse_key_hex, read_key_file, write_key_file

KEY = bytes(range(7, 39))
HOT_VALUES = {
    codec.MSG_SYSTEM_TIME: (1_600_000_000_000_000, 1234),
    codec.MSG_ATTITUDE: (10, 0.1, -0.2, 0.0, 0.0, 0.0, 0.0),
    codec.MSG_LOCAL_POSITION_NED: (20, 1.5, -2.5, -3.5, 0.1, 0.2, 0.0),
    codec.MSG_SET_POSITION_TARGET_LOCAL_NED: (30, 1, 1, 1, 0xE3F, *[0.0] * 6, 1.0, 2.0, -20.0, 0.0, 0.0),
    codec.MSG_NAMED_VALUE_FLOAT: (40, b"m_true", 1.8),
    codec.MSG_DEBUG_VECT: (b"s", 50_000, 1.0, 2.0, 3.0),
}


@pytest.mark.parametrize("mid", sorted(HOT_VALUES))
def test_signed_fast_frames_are_pymavlinks_bytes(mid):
    ep = MavlinkEndpoint(3, 1, signing_key=KEY, link_id=5)
    ep.mav.signing.timestamp = 987_654_321
    ours = ep.pack_hot(mid, HOT_VALUES[mid])
    ref = mavlink2.MAVLink(None, 3, 1)
    ref.signing.secret_key, ref.signing.link_id, ref.signing.sign_outgoing = KEY, 5, True
    ref.signing.timestamp = 987_654_321
    assert ours == bytes(mavlink2.mavlink_map[mid](*HOT_VALUES[mid]).pack(ref))
    assert ep.mav.signing.timestamp == 987_654_322  # one tick per signed frame, as pymavlink


def _signed(sysid: int, ts: int, key: bytes = KEY, msg=None) -> bytes:
    mav = mavlink2.MAVLink(None, sysid, 190)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = key, True, ts
    return bytes((msg or mav.heartbeat_encode(6, 8, 0, 0, 0)).pack(mav))


def test_a_key_holder_with_a_clock_ahead_cannot_lock_the_stream_out():
    ep = MavlinkEndpoint(1, signing_key=KEY)
    now = signing_timestamp_now()
    ahead = now + int(2 * FUTURE_TOLERANCE_S * 100_000)
    assert ep.feed(_signed(255, ahead), ("127.0.0.1", 9)) == []
    assert ep.rejected["future_timestamp"] == 1
    # the genuine stream (same link id, sysid, compid), stamped now, still gets through
    assert len(ep.feed(_signed(255, now + 10), ("127.0.0.1", 9))) == 1
    assert len(ep.feed(_signed(255, now + 11), ("127.0.0.1", 9))) == 1
    assert ep.feed(_signed(255, now + 11), ("127.0.0.1", 9)) == []  # a replay of the last one
    assert ep.rejected["replayed"] == 1


def test_refusals_are_counted_per_sender_and_kind_and_stay_bounded():
    ep = MavlinkEndpoint(1, signing_key=KEY)
    mav = mavlink2.MAVLink(None, 255, 190)
    disarm = bytes(mav.command_long_encode(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav))
    mute = bytes(mav.command_long_encode(1, 1, 511, 0, 32, -1, 0, 0, 0, 0, 0).pack(mav))
    ep.feed(disarm, ("127.0.0.1", 5000))
    ep.feed(disarm, ("127.0.0.1", 5000))
    ep.feed(mute, ("127.0.0.1", 5001))
    forged = _signed(255, signing_timestamp_now(), key=bytes(32))
    ep.feed(forged, ("127.0.0.1", 5002))
    assert dict(ep.refused_from) == {
        (("127.0.0.1", 5000), "disarm", "unsigned"): 2,
        (("127.0.0.1", 5001), "set_message_interval", "unsigned"): 1,
        (("127.0.0.1", 5002), "HEARTBEAT", "bad_signature"): 1,
    }
    for port in range(10_000, 10_000 + 2 * MAX_TRACKED):
        ep.feed(disarm, ("127.0.0.1", port))
    assert len(ep.refused_from) == MAX_TRACKED and ep.untracked == 2 * MAX_TRACKED - (MAX_TRACKED - 3)


def test_peer_cap_bounds_who_gets_telemetry():
    ep = MavlinkEndpoint(1, max_peers=4)
    mav = mavlink2.MAVLink(None, 9, 9)
    hb = bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
    for port in range(20_000, 20_010):
        assert len(ep.feed(hb, ("127.0.0.1", port))) == 1  # read and answered to the cap only
    assert len(ep.destinations) == 4 and ep.peers_refused == 6
    with pytest.raises(ConfigError, match="max_peers"):
        MavlinkEndpoint(1, max_peers=0)


def test_key_file_is_private_and_read_back(tmp_path):
    key = new_key()
    assert len(key) == 32 and key != new_key()
    path = write_key_file(tmp_path / "k", key)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert read_key_file(path) == key
    with pytest.raises(FileExistsError):
        write_key_file(path, key)  # never overwrites (O_EXCL)
    (tmp_path / "bad").write_text("xyz")
    with pytest.raises(ConfigError, match="--signing-key-file: must be hex"):
        read_key_file(tmp_path / "bad")
    with pytest.raises(ConfigError, match=r"sitl\.signing_key: must be 32 bytes"):
        parse_key_hex("00ff", "sitl.signing_key")


def test_a_restarted_endpoint_does_not_reopen_the_replay_window(tmp_path):
    state = tmp_path / ".vehicle_0_signing.json"
    now = signing_timestamp_now()
    captured = [_signed(255, now + i) for i in range(5)]
    with MavlinkEndpoint(1, signing_key=KEY, signing_state=state) as ep:
        for frame in captured:
            assert len(ep.feed(frame, ("127.0.0.1", 9))) == 1
    assert state.exists()  # saved at close
    with MavlinkEndpoint(1, signing_key=KEY, signing_state=state) as restarted:
        for frame in captured:  # an attacker replays what it captured before the restart
            assert restarted.feed(frame, ("127.0.0.1", 9)) == []
        assert restarted.rejected["replayed"] == 5
        assert len(restarted.feed(_signed(255, now + 5), ("127.0.0.1", 9))) == 1  # the live stream goes on
    with MavlinkEndpoint(1, signing_key=KEY) as forgetful:  # what persistence prevents
        assert len(forgetful.feed(captured[0], ("127.0.0.1", 9))) == 1
