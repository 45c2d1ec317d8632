"""MavlinkEndpoint over real loopback sockets: peers, fast path, tlog, signing, rejections."""

from __future__ import annotations

import os
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.errors import ConfigError
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint, parse_udp_url
from fomuav_link.transport.tlog import TlogWriter, read_tlog

KEY = bytes(range(32))


def _drain(ep: MavlinkEndpoint, n: int, timeout: float = 2.0) -> list:
    out, end = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        if ep.wait(0.05):
            out.extend(ep.receive())
    return out


def test_vehicle_and_controller_endpoints(tmp_path):
    veh = MavlinkEndpoint(1, 1, bind=("127.0.0.1", 0), peer_timeout=0.3, tlog=TlogWriter(tmp_path / "v.tlog"))
    with veh:
        with MavlinkEndpoint(200, 0, remotes=[veh.address]) as ctl:
            ctl_addr = ctl.address
            assert veh.destinations == ()
            veh.send(veh.mav.heartbeat_encode(2, 12, 0, 0, 3))  # nobody to send to: not logged
            ctl.send_hot(
                codec.MSG_SET_POSITION_TARGET_LOCAL_NED, (10, 1, 1, 1, 512, *[0.0] * 6, 1.0, 2.0, -3.0, 0.0, 0.0)
            )
            ctl.send(ctl.mav.heartbeat_encode(6, 8, 0, 0, 0))
            (sp, hb) = _drain(veh, 2)
            assert sp.name == "SET_POSITION_TARGET_LOCAL_NED" and isinstance(sp.msg, codec.SetPositionTargetLocalNed)
            assert (sp.msg.afx, sp.msg.afy, sp.msg.afz, sp.msg.type_mask, sp.sysid) == (1.0, 2.0, -3.0, 512, 200)
            assert hb.name == "HEARTBEAT" and hb.msg.type == 6 and hb.addr == ctl.address
            assert veh.peers == (ctl.address,)
            veh.send_hot(codec.MSG_LOCAL_POSITION_NED, (10, 1.5, 2.5, -3.5, 0.0, 0.0, 0.0))
            (lpn,) = _drain(ctl, 1)
            assert (lpn.msg.x, lpn.msg.z, lpn.sysid, lpn.compid) == (1.5, -3.5, 1, 1)
            assert [ctl.seq, veh.seq] == [2, 2]  # one sequence for fast and pymavlink packets
        assert veh.expire_peers(now=time.monotonic() + 0.1) == []  # heard within peer_timeout
        assert (
            veh.expire_peers(now=time.monotonic() + 0.35) == [ctl_addr] and veh.peers == () and veh.peers_dropped == 1
        )
    log = read_tlog(tmp_path / "v.tlog")
    assert [codec.split_frames(r.packet)[0][0].msg_id for r in log.records] == [84, 0, 32]


def test_rejections_are_counted_by_reason():
    ep = MavlinkEndpoint(1)
    mav = mavlink2.MAVLink(None, 9, 9)
    good = bytes(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
    assert len(ep.feed(good, ("127.0.0.1", 9))) == 1
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 1
    unknown = bytearray(good)
    unknown[7:10] = (0xEE, 0xEE, 0x0E)  # message id 0x0EEEEE is not in the dialect
    for data in (bytes(bad_crc), bytes(unknown), b"hello", good[:5], good[:-1]):
        assert ep.feed(data, ("127.0.0.1", 9)) == []
    assert dict(ep.rejected) == {"bad_crc": 1, "unknown_message": 1, "malformed": 1, "truncated": 2}


def test_signing_refuses_unsigned_bad_and_replayed_frames(tmp_path):
    with MavlinkEndpoint(1, 1, bind=("127.0.0.1", 0), signing_key=KEY) as veh:
        signer = mavlink2.MAVLink(None, 200, 1)
        signer.signing.secret_key, signer.signing.sign_outgoing = KEY, True
        signer.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        forger = mavlink2.MAVLink(None, 201, 1)
        forger.signing.secret_key, forger.signing.sign_outgoing = os.urandom(32), True
        forger.signing.timestamp = signer.signing.timestamp
        plain = mavlink2.MAVLink(None, 202, 1)
        signed = bytes(signer.heartbeat_encode(6, 8, 0, 0, 0).pack(signer))
        src = ("127.0.0.1", 5)
        assert len(veh.feed(signed, src)) == 1
        assert veh.feed(signed, src) == []  # the same timestamp again
        assert veh.feed(bytes(forger.heartbeat_encode(6, 8, 0, 0, 0).pack(forger)), src) == []
        assert veh.feed(bytes(plain.heartbeat_encode(6, 8, 0, 0, 0).pack(plain)), src) == []
        assert dict(veh.rejected) == {"replayed": 1, "bad_signature": 1, "unsigned": 1}
        # what the vehicle sends is signed and checks out with pymavlink
        buf = veh.pack_hot(codec.MSG_LOCAL_POSITION_NED, (1, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0))
        checker = mavlink2.MAVLink(None, 250, 1)
        checker.signing.secret_key = KEY
        msg = checker.decode(bytearray(buf))
        assert msg.get_type() == "LOCAL_POSITION_NED" and msg.get_signed() and checker.signing.goodsig_count == 1


def test_bad_arguments_name_themselves():
    with pytest.raises(ConfigError, match="system_id"):
        MavlinkEndpoint(0)
    with pytest.raises(ConfigError, match="signing_key"):
        MavlinkEndpoint(1, signing_key=b"short")
    with pytest.raises(ConfigError, match="--out"):
        parse_udp_url("tcp:1.2.3.4")
    assert parse_udp_url("udp:127.0.0.1:14550") == ("127.0.0.1", 14550)


def test_receive_only_passes_over_other_frames_and_tlog_keeps_one_write_per_datagram(tmp_path):
    lpn = codec.encode_local_position_ned(0, 2, 1, 10, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0)
    att = codec.encode_attitude(1, 2, 1, 10, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0)
    dbv = codec.encode_debug_vect(2, 2, 1, b"s", 10_000, 1.0, 2.0, 3.0)
    ep = MavlinkEndpoint(1, 1, bind=("127.0.0.1", 0), tlog=TlogWriter(tmp_path / "a.tlog"))
    with ep:
        got = ep.feed(att + lpn + dbv, ("127.0.0.1", 9), only=frozenset({codec.MSG_LOCAL_POSITION_NED}))
        assert [r.name for r in got] == ["LOCAL_POSITION_NED"] and ep.skipped == 2
        assert (got[0].msg.x, got[0].msg.z) == (1.0, -3.0)
        every = ep.feed(att + lpn + dbv, ("127.0.0.1", 9))  # DEBUG_VECT by the fast codec too
        assert [r.name for r in every] == ["ATTITUDE", "LOCAL_POSITION_NED", "DEBUG_VECT"]
        assert every[2].msg.name == "s" and every[2].msg.time_usec == 10_000 and every[2].msg.z == 3.0
    records = read_tlog(tmp_path / "a.tlog").records
    assert [r.packet for r in records] == [lpn, att, lpn, dbv]  # received frames, in order
