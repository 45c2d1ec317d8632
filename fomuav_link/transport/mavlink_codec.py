"""A small hand-written MAVLink 2 codec for the hot messages, byte-identical to pymavlink's.

SPEC section 7 measured MAVLink at about a third of the co-simulation's time; most of it is
pymavlink's generic message objects. This module frames, checks and (un)packs the four messages
that travel every control step, with ``struct`` and a C CRC, and nothing else:

=====  ===============================  =========  ===========================================
 id    message                          crc_extra  fields, in pymavlink's (XML) order
=====  ===============================  =========  ===========================================
 2     SYSTEM_TIME                      137        time_unix_usec, time_boot_ms
 30    ATTITUDE                         39         time_boot_ms, roll, pitch, yaw, rollspeed,
                                                   pitchspeed, yawspeed
 32    LOCAL_POSITION_NED               185        time_boot_ms, x, y, z, vx, vy, vz
 84    SET_POSITION_TARGET_LOCAL_NED    143        time_boot_ms, target_system, target_component,
                                                   coordinate_frame, type_mask, x, y, z, vx, vy,
                                                   vz, afx, afy, afz, yaw, yaw_rate
 251   NAMED_VALUE_FLOAT                170        time_boot_ms, name (bytes, <= 10), value
=====  ===============================  =========  ===========================================

Encoding (MAVLink 2; every other message goes through pymavlink, see
:mod:`fomuav_link.transport.mavlink_endpoint`)::

    buf = encode_local_position_ned(seq, sysid, compid, time_boot_ms, x, y, z, vx, vy, vz)
    buf = encode(MSG_SET_POSITION_TARGET_LOCAL_NED, seq, sysid, compid, values)  # XML order

The bytes equal ``pymavlink`` ``msg.pack(mav)`` for the same ``seq``/``sysid``/``compid``: same
field order on the wire, float32 rounding by ``struct``, trailing zero bytes of the payload
truncated (at least one byte kept), CRC-16/MCRF4XX over header, payload and ``crc_extra``.
:func:`sign_frame` turns such a frame into the signed frame pymavlink would send with the same
key, link id and signing timestamp (byte-identical, tested).

Decoding: :func:`split_frames` cuts a UDP datagram into :class:`Frame` objects (MAVLink 1 or 2,
signed or not) or names why it cannot (:data:`REASON_MALFORMED`, :data:`REASON_TRUNCATED`,
:data:`REASON_INCOMPATIBLE`); :func:`crc_ok` checks a frame against a ``crc_extra``;
:func:`decode_hot` unpacks the payload of a hot message into a named tuple whose field names
are pymavlink's (``msg.x``, ``msg.afz``, ``msg.get_type()``).
"""

from __future__ import annotations

import binascii
import hashlib
import struct
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

__all__ = [
    "MSG_SYSTEM_TIME",
    "MSG_ATTITUDE",
    "MSG_LOCAL_POSITION_NED",
    "MSG_SET_POSITION_TARGET_LOCAL_NED",
    "MSG_NAMED_VALUE_FLOAT",
    "MSG_DEBUG_VECT",
    "NamedValueFloat",
    "DebugVect",
    "encode_named_value_float",
    "encode_debug_vect",
    "HOT_MESSAGES",
    "HotSpec",
    "SystemTime",
    "Attitude",
    "LocalPositionNed",
    "SetPositionTargetLocalNed",
    "Frame",
    "REASON_MALFORMED",
    "REASON_TRUNCATED",
    "REASON_INCOMPATIBLE",
    "MAGIC_V1",
    "MAGIC_V2",
    "IFLAG_SIGNED",
    "SIGNATURE_LEN",
    "crc16",
    "crc16_stdlib",
    "frame_length",
    "split_frames",
    "crc_ok",
    "encode",
    "encode_system_time",
    "encode_attitude",
    "encode_local_position_ned",
    "encode_set_position_target_local_ned",
    "sign_frame",
    "decode_hot",
]

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13  # link id (1) + timestamp (6) + signature (6)
HEADER_V2 = 10
HEADER_V1 = 6

REASON_MALFORMED = "malformed"  # no MAVLink start byte where a frame must begin
REASON_TRUNCATED = "truncated"  # a frame shorter than its header says
REASON_INCOMPATIBLE = "incompatible_flags"  # MAVLink 2 incompat flags other than "signed"

MSG_SYSTEM_TIME = 2
MSG_COMMAND_INT = 75
MSG_COMMAND_LONG = 76
MSG_SET_ATTITUDE_TARGET = 82
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_SET_POSITION_TARGET_LOCAL_NED = 84
MSG_NAMED_VALUE_FLOAT = 251
MSG_DEBUG_VECT = 250


# --------------------------------------------------------------------------- CRC

# MCRF4XX is the bit-reflected CCITT CRC: reflect every byte, run binascii's CCITT (MSB first)
# with the reflected initial value (0xFFFF again), reflect the 16-bit result.
_REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def crc16_stdlib(data: bytes) -> int:
    """CRC-16/MCRF4XX with the standard library only (the fallback of :func:`crc16`)."""
    c = binascii.crc_hqx(bytes(data).translate(_REV8), 0xFFFF)
    return (_REV8[c & 0xFF] << 8) | _REV8[c >> 8]


try:  # fastcrc is a dependency of pymavlink, which uses the same function
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx  # type: ignore[import-not-found]
except Exception:  # pragma: no cover - exercised only without fastcrc
    _mcrf4xx = None

#: CRC-16/MCRF4XX (MAVLink's X.25 checksum, initial value 0xFFFF) of a bytes-like object.
crc16 = _mcrf4xx if _mcrf4xx is not None else crc16_stdlib


# --------------------------------------------------------------------------- hot messages


def _get_type(self) -> str:
    return self.MSG_NAME


class SystemTime(NamedTuple):
    """SYSTEM_TIME: ``time_unix_usec`` (us), ``time_boot_ms`` (ms)."""

    time_unix_usec: int
    time_boot_ms: int
    MSG_NAME = "SYSTEM_TIME"
    get_type = _get_type


class Attitude(NamedTuple):
    """ATTITUDE: time (ms), roll/pitch/yaw (rad), body rates (rad/s); float32 on the wire."""

    time_boot_ms: int
    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float
    MSG_NAME = "ATTITUDE"
    get_type = _get_type


class LocalPositionNed(NamedTuple):
    """LOCAL_POSITION_NED: time (ms), position (m, NED), velocity (NED; here the a-order
    velocity in m/s^a); float32 on the wire."""

    time_boot_ms: int
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    MSG_NAME = "LOCAL_POSITION_NED"
    get_type = _get_type


class SetPositionTargetLocalNed(NamedTuple):
    """SET_POSITION_TARGET_LOCAL_NED in pymavlink's field order; ``afx, afy, afz`` m/s^2 or, with
    POSITION_TARGET_TYPEMASK_FORCE_SET (512) in ``type_mask``, N (NED)."""

    time_boot_ms: int
    target_system: int
    target_component: int
    coordinate_frame: int
    type_mask: int
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    afx: float
    afy: float
    afz: float
    yaw: float
    yaw_rate: float
    MSG_NAME = "SET_POSITION_TARGET_LOCAL_NED"
    get_type = _get_type


class NamedValueFloat(NamedTuple):
    """NAMED_VALUE_FLOAT: time (ms), ``name`` (str when decoded; bytes <= 10 when encoding), value."""

    time_boot_ms: int
    name: str
    value: float
    MSG_NAME = "NAMED_VALUE_FLOAT"
    get_type = _get_type


class DebugVect(NamedTuple):
    """DEBUG_VECT: ``name`` (str when decoded; bytes <= 10 when encoding), time (us), x, y, z (float32)."""

    name: str
    time_usec: int
    x: float
    y: float
    z: float
    MSG_NAME = "DEBUG_VECT"
    get_type = _get_type


@dataclass(frozen=True)
class HotSpec:
    """How one hot message is laid out: ``wire`` struct (fields sorted by size, as MAVLink
    sends them), ``order[i]`` = index in the wire tuple of XML field ``i``."""

    msg_id: int
    name: str
    crc_extra: int
    wire: struct.Struct
    order: tuple[int, ...]
    tuple_type: type

    @cached_property
    def identity(self) -> bool:
        """Wire order is the XML order (no permutation needed)."""
        return self.order == tuple(range(len(self.order)))

    def to_wire(self, values) -> tuple:
        """Values in XML order -> values in wire order."""
        out = [None] * len(self.order)
        for i, j in enumerate(self.order):
            out[j] = values[i]
        return tuple(out)


HOT_MESSAGES: dict[int, HotSpec] = {
    MSG_SYSTEM_TIME: HotSpec(MSG_SYSTEM_TIME, "SYSTEM_TIME", 137, struct.Struct("<QI"), (0, 1), SystemTime),
    MSG_ATTITUDE: HotSpec(MSG_ATTITUDE, "ATTITUDE", 39, struct.Struct("<I6f"), tuple(range(7)), Attitude),
    MSG_LOCAL_POSITION_NED: HotSpec(
        MSG_LOCAL_POSITION_NED, "LOCAL_POSITION_NED", 185, struct.Struct("<I6f"), tuple(range(7)), LocalPositionNed
    ),
    # wire: time_boot_ms, x..yaw_rate (11 f), type_mask, target_system, target_component, coordinate_frame
    MSG_SET_POSITION_TARGET_LOCAL_NED: HotSpec(
        MSG_SET_POSITION_TARGET_LOCAL_NED,
        "SET_POSITION_TARGET_LOCAL_NED",
        143,
        struct.Struct("<I11fHBBB"),
        (0, 13, 14, 15, 12, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11),
        SetPositionTargetLocalNed,
    ),
    MSG_NAMED_VALUE_FLOAT: HotSpec(
        MSG_NAMED_VALUE_FLOAT, "NAMED_VALUE_FLOAT", 170, struct.Struct("<If10s"), (0, 2, 1), NamedValueFloat
    ),
    # wire: time_usec, x, y, z, name (the controllers' per-step signals into the vehicle's tlog)
    MSG_DEBUG_VECT: HotSpec(MSG_DEBUG_VECT, "DEBUG_VECT", 49, struct.Struct("<Q3f10s"), (4, 0, 1, 2, 3), DebugVect),
}

_HDR = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def _frame(msg_id: int, crc_extra: int, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    n = len(payload)
    while n > 1 and payload[n - 1] == 0:  # MAVLink 2 payload truncation, as pymavlink does it
        n -= 1
    body = _HDR.pack(MAGIC_V2, n, 0, 0, seq & 0xFF, sysid, compid, msg_id & 0xFFFF, msg_id >> 16) + payload[:n]
    return body + _CRC.pack(crc16(body[1:] + bytes((crc_extra,))))


def encode(msg_id: int, seq: int, sysid: int, compid: int, values) -> bytes:
    """Unsigned MAVLink 2 frame of hot message ``msg_id`` with ``values`` in XML field order."""
    return _ENCODERS[msg_id](seq, sysid, compid, *values)


_LPN = HOT_MESSAGES[MSG_LOCAL_POSITION_NED].wire
_ATT = HOT_MESSAGES[MSG_ATTITUDE].wire
_SYS = HOT_MESSAGES[MSG_SYSTEM_TIME].wire
_SPT = HOT_MESSAGES[MSG_SET_POSITION_TARGET_LOCAL_NED].wire
_NVF = HOT_MESSAGES[MSG_NAMED_VALUE_FLOAT].wire
_DBV = HOT_MESSAGES[MSG_DEBUG_VECT].wire


def encode_local_position_ned(seq, sysid, compid, time_boot_ms, x, y, z, vx, vy, vz) -> bytes:
    """LOCAL_POSITION_NED frame: ``time_boot_ms`` (ms), position ``x, y, z`` (m, NED), velocity
    ``vx, vy, vz`` (NED), rounded to float32 on the wire."""
    return _frame(MSG_LOCAL_POSITION_NED, 185, _LPN.pack(time_boot_ms, x, y, z, vx, vy, vz), seq, sysid, compid)


def encode_attitude(seq, sysid, compid, time_boot_ms, roll, pitch, yaw, rollspeed, pitchspeed, yawspeed) -> bytes:
    """ATTITUDE frame: angles in rad, rates in rad/s."""
    return _frame(
        MSG_ATTITUDE, 39, _ATT.pack(time_boot_ms, roll, pitch, yaw, rollspeed, pitchspeed, yawspeed), seq, sysid, compid
    )


def encode_system_time(seq, sysid, compid, time_unix_usec, time_boot_ms) -> bytes:
    """SYSTEM_TIME frame: ``time_unix_usec`` (us since the Unix epoch), ``time_boot_ms`` (ms)."""
    return _frame(MSG_SYSTEM_TIME, 137, _SYS.pack(time_unix_usec, time_boot_ms), seq, sysid, compid)


def encode_set_position_target_local_ned(
    seq,
    sysid,
    compid,
    time_boot_ms,
    target_system,
    target_component,
    coordinate_frame,
    type_mask,
    x,
    y,
    z,
    vx,
    vy,
    vz,
    afx,
    afy,
    afz,
    yaw,
    yaw_rate,
) -> bytes:
    """SET_POSITION_TARGET_LOCAL_NED frame, arguments in pymavlink's order (after the header)."""
    payload = _SPT.pack(
        time_boot_ms,
        x,
        y,
        z,
        vx,
        vy,
        vz,
        afx,
        afy,
        afz,
        yaw,
        yaw_rate,
        type_mask,
        target_system,
        target_component,
        coordinate_frame,
    )
    return _frame(MSG_SET_POSITION_TARGET_LOCAL_NED, 143, payload, seq, sysid, compid)


def encode_named_value_float(seq, sysid, compid, time_boot_ms, name: bytes, value) -> bytes:
    """NAMED_VALUE_FLOAT frame: ``name`` bytes (at most 10, zero-padded), ``value`` float32."""
    return _frame(MSG_NAMED_VALUE_FLOAT, 170, _NVF.pack(time_boot_ms, value, name), seq, sysid, compid)


def encode_debug_vect(seq, sysid, compid, name: bytes, time_usec, x, y, z) -> bytes:
    """DEBUG_VECT frame: ``name`` bytes (at most 10), ``time_usec`` (us), ``x, y, z`` float32."""
    return _frame(MSG_DEBUG_VECT, 49, _DBV.pack(time_usec, x, y, z, name), seq, sysid, compid)


_SIG_LINK_TS = struct.Struct("<BQ")


def sign_frame(frame: bytes, crc_extra: int, key: bytes, link_id: int, timestamp: int) -> bytes:
    """The signed form of the unsigned MAVLink 2 ``frame``: incompat flag SIGNED set, CRC
    recomputed, then link id, 48-bit ``timestamp`` (10 us units since 2015-01-01) and the first
    6 bytes of SHA-256(key + frame + link id + timestamp), as pymavlink's ``sign_packet``."""
    body = bytearray(frame[:-2])
    body[2] = body[2] | IFLAG_SIGNED
    body += _CRC.pack(crc16(bytes(body[1:]) + bytes((crc_extra,))))
    body += _SIG_LINK_TS.pack(link_id, timestamp)[:7]
    return bytes(body) + hashlib.sha256(key + body).digest()[:6]


_ENCODERS = {
    MSG_SYSTEM_TIME: encode_system_time,
    MSG_ATTITUDE: encode_attitude,
    MSG_LOCAL_POSITION_NED: encode_local_position_ned,
    MSG_SET_POSITION_TARGET_LOCAL_NED: encode_set_position_target_local_ned,
    MSG_NAMED_VALUE_FLOAT: encode_named_value_float,
    MSG_DEBUG_VECT: encode_debug_vect,
}


# --------------------------------------------------------------------------- framing and decoding


class Frame(NamedTuple):
    """One MAVLink frame cut from a datagram. ``raw`` is the whole frame (header to signature);
    ``payload`` as sent (possibly zero-truncated); ``version`` 1 or 2."""

    version: int
    msg_id: int
    seq: int
    sysid: int
    compid: int
    incompat_flags: int
    payload: bytes
    raw: bytes

    @property
    def signed(self) -> bool:
        return bool(self.incompat_flags & IFLAG_SIGNED)


def frame_length(buf: bytes, start: int = 0) -> int | None:
    """Length in bytes of the frame that starts at ``buf[start]`` as its header announces it, or
    None if there are not enough bytes to know, or the start byte is not a MAVLink magic."""
    n = len(buf) - start
    if n < 2:
        return None
    magic = buf[start]
    if magic == MAGIC_V2:
        if n < 3:
            return None
        return HEADER_V2 + buf[start + 1] + 2 + (SIGNATURE_LEN if buf[start + 2] & IFLAG_SIGNED else 0)
    if magic == MAGIC_V1:
        return HEADER_V1 + buf[start + 1] + 2
    return None


def split_frames(datagram: bytes) -> tuple[list[Frame], str | None]:
    """Cut a UDP datagram into back-to-back frames.

    Returns ``(frames, error)``: the frames read before the first problem and the reason of that
    problem (``None`` if the whole datagram was frames). A datagram must start with a frame; bytes
    that are not a frame end the parse (the rest of the datagram is dropped as one error). CRCs
    are not checked here (see :func:`crc_ok`).
    """
    frames: list[Frame] = []
    i, n = 0, len(datagram)
    while i < n:
        magic = datagram[i]
        if magic == MAGIC_V2:
            if n - i < HEADER_V2:
                return frames, REASON_TRUNCATED
            _, plen, iflags, _cflags, seq, sysid, compid, lo, hi = _HDR.unpack_from(datagram, i)
            if iflags & ~IFLAG_SIGNED:
                return frames, REASON_INCOMPATIBLE
            end = i + HEADER_V2 + plen + 2 + (SIGNATURE_LEN if iflags & IFLAG_SIGNED else 0)
            if end > n:
                return frames, REASON_TRUNCATED
            raw = datagram if (i == 0 and end == n and type(datagram) is bytes) else bytes(datagram[i:end])
            frames.append(Frame(2, lo | (hi << 16), seq, sysid, compid, iflags, raw[HEADER_V2 : HEADER_V2 + plen], raw))
        elif magic == MAGIC_V1:
            if n - i < HEADER_V1:
                return frames, REASON_TRUNCATED
            plen = datagram[i + 1]
            end = i + HEADER_V1 + plen + 2
            if end > n:
                return frames, REASON_TRUNCATED
            raw = bytes(datagram[i:end])
            frames.append(Frame(1, raw[5], raw[2], raw[3], raw[4], 0, raw[HEADER_V1 : HEADER_V1 + plen], raw))
        else:
            return frames, REASON_MALFORMED
        i = end
    return frames, None


def crc_ok(frame: Frame, crc_extra: int) -> bool:
    """Whether the frame's checksum matches its header and payload with ``crc_extra``."""
    raw = frame.raw
    hlen = HEADER_V2 if frame.version == 2 else HEADER_V1
    end = hlen + len(frame.payload)
    return crc16(raw[1:end] + bytes((crc_extra,))) == _CRC.unpack_from(raw, end)[0]


def decode_hot(frame: Frame):
    """The named tuple of a hot message's payload (zero-extended as MAVLink 2 requires), or None
    if ``frame.msg_id`` is not one of :data:`HOT_MESSAGES`. The CRC must have been checked."""
    spec = HOT_MESSAGES.get(frame.msg_id)
    if spec is None:
        return None
    size = spec.wire.size
    p = frame.payload
    if len(p) < size:
        p = p + bytes(size - len(p))
    elif len(p) > size:
        p = p[:size]
    w = spec.wire.unpack(p)
    if spec.identity:
        return spec.tuple_type._make(w)
    if frame.msg_id == MSG_NAMED_VALUE_FLOAT:  # char[10] -> str, as pymavlink decodes it
        return NamedValueFloat(w[0], w[2].split(b"\0", 1)[0].decode("ascii", errors="replace"), w[1])
    if frame.msg_id == MSG_DEBUG_VECT:
        return DebugVect(w[4].split(b"\0", 1)[0].decode("ascii", errors="replace"), w[0], w[1], w[2], w[3])
    return spec.tuple_type._make([w[j] for j in spec.order])
