"""The hand-written codec is byte-identical to pymavlink on random values, and decodes back."""

from __future__ import annotations

import math
import random
import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.transport import mavlink_codec as codec


def _rand_f32(rng: random.Random) -> float:
    """A float from a spread of magnitudes, zeros, negative zero, subnormals and non-finite values."""
    r = rng.random()
    if r < 0.1:
        return rng.choice([0.0, -0.0, math.inf, -math.inf, math.nan, 1e-42, 3.4e38])
    return rng.uniform(-1, 1) * 10 ** rng.uniform(-8, 8)


def _values(msg_id: int, rng: random.Random) -> tuple:
    if msg_id == codec.MSG_SYSTEM_TIME:
        return (rng.randrange(0, 2**64), rng.randrange(0, 2**32))
    if msg_id == codec.MSG_NAMED_VALUE_FLOAT:
        name = bytes(rng.choice(b"abcdefghijklmnopqrstuvwxyz_0123456789") for _ in range(rng.randrange(1, 11)))
        return (rng.randrange(2**32), name, _rand_f32(rng))
    if msg_id == codec.MSG_DEBUG_VECT:
        name = bytes(rng.choice(b"abcdefghijklmnopqrstuvwxyz_0123456789") for _ in range(rng.randrange(1, 11)))
        return (name, rng.randrange(0, 2**64), _rand_f32(rng), _rand_f32(rng), _rand_f32(rng))
    if msg_id == codec.MSG_SET_POSITION_TARGET_LOCAL_NED:
        ints = (rng.randrange(2**32), rng.randrange(256), rng.randrange(256), rng.randrange(256), rng.randrange(2**16))
        # zeros at the end exercise the payload truncation
        floats = [_rand_f32(rng) if rng.random() < 0.7 else 0.0 for _ in range(11)]
        return (*ints, *floats)
    return (rng.randrange(2**32), *[_rand_f32(rng) if rng.random() < 0.8 else 0.0 for _ in range(6)])


@pytest.mark.parametrize("msg_id", sorted(codec.HOT_MESSAGES))
def test_encode_is_byte_identical_to_pymavlink(msg_id):
    rng = random.Random(msg_id)
    mav = mavlink2.MAVLink(None, 0, 0)
    cls = mavlink2.mavlink_map[msg_id]
    assert codec.HOT_MESSAGES[msg_id].crc_extra == cls.crc_extra
    assert codec.HOT_MESSAGES[msg_id].tuple_type._fields == tuple(cls.fieldnames)
    spec = codec.HOT_MESSAGES[msg_id]
    assert [cls.ordered_fieldnames[j] for j in spec.order] == cls.fieldnames  # the wire permutation
    for i in range(500):
        values = _values(msg_id, rng)
        if i == 0:
            values = tuple(b"" if isinstance(v, bytes) else 0 for v in values)  # all-zero payload keeps one byte
        seq, sysid, compid = rng.randrange(256), rng.randrange(1, 256), rng.randrange(256)
        mav.seq, mav.srcSystem, mav.srcComponent = seq, sysid, compid
        expected = bytes(cls(*values).pack(mav))
        got = codec.encode(msg_id, seq, sysid, compid, values)
        assert got == expected, (i, values)
        frames, err = codec.split_frames(got)
        assert err is None and len(frames) == 1 and codec.crc_ok(frames[0], cls.crc_extra)
        back = codec.decode_hot(frames[0])
        ref = mav.decode(bytearray(got))
        for name in cls.fieldnames:
            a, b = getattr(back, name), getattr(ref, name)
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), name
        assert back.get_type() == cls.msgname


def test_named_encoders_match_generic():
    args = (5, 2, 1, 1234, 1.0, -2.0, 3.0, 0.5, 0.0, -0.25)
    assert codec.encode_local_position_ned(*args) == codec.encode(codec.MSG_LOCAL_POSITION_NED, 5, 2, 1, args[3:])
    assert codec.encode_attitude(*args) == codec.encode(codec.MSG_ATTITUDE, 5, 2, 1, args[3:])
    assert codec.encode_system_time(5, 2, 1, 10**15, 77) == codec.encode(codec.MSG_SYSTEM_TIME, 5, 2, 1, (10**15, 77))
    assert codec.encode_named_value_float(5, 2, 1, 77, b"m_true", 1.8) == codec.encode(
        codec.MSG_NAMED_VALUE_FLOAT, 5, 2, 1, (77, b"m_true", 1.8)
    )
    spt = (10, 2, 1, 1, 512, *[0.0] * 6, 1.0, 2.0, -3.0, 0.0, 0.0)
    assert codec.encode_set_position_target_local_ned(5, 2, 1, *spt) == codec.encode(
        codec.MSG_SET_POSITION_TARGET_LOCAL_NED, 5, 2, 1, spt
    )


def test_crc_implementations_agree():
    rng = random.Random(3)
    for n in range(0, 300, 7):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert codec.crc16(data) == codec.crc16_stdlib(data)
    assert codec.crc16_stdlib(b"123456789") == 0x6F91  # CRC-16/MCRF4XX check value


def test_split_frames_reasons():
    frame = codec.encode_local_position_ned(0, 1, 1, 10, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert codec.split_frames(frame + frame)[1] is None and len(codec.split_frames(frame + frame)[0]) == 2
    for cut in range(1, len(frame)):
        frames, err = codec.split_frames(frame[:cut])
        assert frames == [] and err == codec.REASON_TRUNCATED, cut
    assert codec.split_frames(b"\x00" + frame) == ([], codec.REASON_MALFORMED)
    frames, err = codec.split_frames(frame + b"junk")
    assert len(frames) == 1 and err == codec.REASON_MALFORMED
    bad = bytearray(frame)
    bad[2] = 0x02  # an incompat flag we do not know
    assert codec.split_frames(bytes(bad)) == ([], codec.REASON_INCOMPATIBLE)
    bad = bytearray(frame)
    bad[12] ^= 0x40
    f, _ = codec.split_frames(bytes(bad))
    assert not codec.crc_ok(f[0], 185) and codec.crc_ok(codec.split_frames(frame)[0][0], 185)
    mav = mavlink2.MAVLink(None, 3, 4)
    v1 = bytes(mav.heartbeat_encode(2, 12, 0, 0, 0, 3).pack(mav, force_mavlink1=True))
    (f1,), err = codec.split_frames(v1)
    assert err is None and f1.version == 1 and f1.msg_id == 0 and (f1.sysid, f1.compid) == (3, 4)
    assert codec.crc_ok(f1, 50)


def test_frame_length_reads_the_header():
    frame = codec.encode_system_time(0, 1, 1, 123, 4)
    assert codec.frame_length(frame) == len(frame)
    assert codec.frame_length(frame[:1]) is None and codec.frame_length(b"\x00\x05\x00") is None
    assert struct.unpack_from("<H", frame, len(frame) - 2)[0] == codec.crc16(frame[1:-2] + bytes([137]))


def test_our_mavlink_numbers_are_pymavlinks():
    from pymavlink.dialects.v20 import common as m

    from fomuav_link.transport import mavlink_codec as codec
    from fomuav_link.transport import wire

    assert wire.MAV_FRAME_LOCAL_NED == m.MAV_FRAME_LOCAL_NED
    assert wire.TYPEMASK_FORCE_SET == m.POSITION_TARGET_TYPEMASK_FORCE_SET
    assert wire.TYPEMASK_ACCEL_IGNORE == (
        m.POSITION_TARGET_TYPEMASK_AX_IGNORE
        | m.POSITION_TARGET_TYPEMASK_AY_IGNORE
        | m.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    )
    assert wire.ATTITUDE_TYPEMASK_BODY_RATES_IGNORE == (
        m.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | m.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        | m.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    )
    assert wire.ATTITUDE_TYPEMASK_THROTTLE_ATTITUDE_IGNORE == (
        m.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE | m.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    )
    for name in (
        "SYSTEM_TIME",
        "COMMAND_INT",
        "COMMAND_LONG",
        "SET_ATTITUDE_TARGET",
        "ATTITUDE",
        "LOCAL_POSITION_NED",
        "SET_POSITION_TARGET_LOCAL_NED",
        "NAMED_VALUE_FLOAT",
        "DEBUG_VECT",
    ):
        assert getattr(codec, f"MSG_{name}") == getattr(m, f"MAVLINK_MSG_ID_{name}"), name
