"""What a MAVLink message asks of a vehicle: its *kind*, and whether it only observes.

The kind of a message is its name, or for COMMAND_LONG / COMMAND_INT the command (``arm``,
``disarm``, ``set_message_interval``, ``do_set_mode``, ``command_<id>``...). Kinds are split in two:
*observer* kinds (:data:`OBSERVER_KINDS`: reading the vehicle, what a ground station that
watches sends) and *control* kinds (everything else: setpoints, arming, modes, stream rates,
parameter writes, and anything not known to be harmless). Used by the vehicles' per-peer ledger
(:mod:`fomuav_link.sitl.peers`) and for frames refused by signing
(:class:`~fomuav_link.transport.mavlink_endpoint.MavlinkEndpoint`).
"""

from __future__ import annotations

import math
import struct

__all__ = ["OBSERVER_KINDS", "message_kind", "command_kind", "is_control", "frame_kind"]

#: message kinds that only read the vehicle (see the module docstring)
OBSERVER_KINDS = frozenset(
    (
        "HEARTBEAT",
        "PING",
        "TIMESYNC",
        "SYSTEM_TIME",
        "PARAM_REQUEST_LIST",
        "PARAM_REQUEST_READ",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT",
        "MISSION_ACK",
        "REQUEST_DATA_STREAM",  # PX4 (and this vehicle) ignore it
        "FILE_TRANSFER_PROTOCOL",
        "request_message",
        "request_autopilot_capabilities",
        "get_message_interval",
        "get_home_position",
        "request_protocol_version",
    )
)

_COMMAND_KINDS = {
    510: "get_message_interval",
    511: "set_message_interval",
    512: "request_message",
    520: "request_autopilot_capabilities",
    519: "request_protocol_version",
    410: "get_home_position",
    176: "do_set_mode",
    22: "takeoff",
    21: "land",
    20: "return_to_launch",
    192: "do_reposition",
    300: "mission_start",
}


def command_kind(command: int, param1: float) -> str:
    """The kind of a MAV_CMD with its ``param1`` (arm or disarm for 400)."""
    if command == 400:
        if not math.isfinite(param1):
            return "arm_disarm"
        return "arm" if param1 >= 0.5 else "disarm"
    return _COMMAND_KINDS.get(command, f"command_{command}")


def message_kind(name: str, msg) -> str:
    """The kind of a decoded message ``msg`` named ``name`` (see the module docstring)."""
    if name not in ("COMMAND_LONG", "COMMAND_INT"):
        return name
    return command_kind(int(msg.command), float(msg.param1))


_CMD_TAIL = struct.Struct("<H")  # COMMAND_LONG and COMMAND_INT both carry `command` at byte 28
_P1 = struct.Struct("<f")


def frame_kind(msg_id: int, name: str, payload: bytes) -> str:
    """The kind of an undecoded frame (``payload`` as sent, possibly zero-truncated): the name,
    or the command read straight from a COMMAND_LONG (76) / COMMAND_INT (75) payload."""
    if msg_id not in (75, 76):
        return name
    p = bytes(payload) + bytes(max(0, 30 - len(payload)))
    return command_kind(_CMD_TAIL.unpack_from(p, 28)[0], _P1.unpack_from(p, 0)[0])


def is_control(kind: str) -> bool:
    """Whether a message kind acts on the vehicle (anything not in :data:`OBSERVER_KINDS`)."""
    return kind not in OBSERVER_KINDS
