"""COMMAND_LONG / COMMAND_INT of one vehicle: exactly one COMMAND_ACK per command addressed to it,
with PX4's results (PX4-NOTES section 3; the table is in sitl/README.md).

A NaN in a parameter a command does not use means "unused" (MAVLink; MAVSDK sends NaN). A NaN
or Inf where a number is needed is ``DENIED`` (counted as ``non_finite``). Refusals also send a
STATUSTEXT (by :class:`~.flight.Flight`). :func:`execute` returns what to answer; the vehicle
sends the ACK (to the sender, ``progress`` 0) and then the replies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fomuav_link.transport.px4_modes import MODE_BY_NAME, mode_from_set_mode

from .telemetry import local_from_global

__all__ = ["CommandResult", "execute", "COMMAND_NAMES"]

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
FORCE_MAGIC = 21196

COMMAND_NAMES = {
    400: "arm_disarm",
    22: "nav_takeoff",
    21: "nav_land",
    20: "nav_return_to_launch",
    176: "do_set_mode",
    192: "do_reposition",
    300: "mission_start",
    511: "set_message_interval",
    510: "get_message_interval",
    512: "request_message",
    520: "request_autopilot_capabilities",
    410: "get_home_position",
}
_FLIGHT_COMMANDS = (400, 22, 21, 20, 176, 192, 300)
_LEGACY_REQUESTS = {520: 148, 410: 242}  # AUTOPILOT_CAPABILITIES, GET_HOME_POSITION


@dataclass
class CommandResult:
    """``result`` (MAV_RESULT), ``reason`` (result_param2, 0 = none), ``replies`` (message ids
    to send to the requester after the ACK), ``extra`` (pymavlink messages to send after it)."""

    result: int = ACCEPTED
    reason: int = 0
    replies: list[int] = field(default_factory=list)
    extra: list = field(default_factory=list)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def execute(vehicle, r) -> CommandResult:
    """Run the command of received message ``r`` (COMMAND_LONG or COMMAND_INT) on ``vehicle`` (a
    :class:`~.vehicle.VehicleEndpoint`)."""
    m = r.msg
    cmd = int(m.command)
    fl = vehicle.flight
    p = [float(getattr(m, f"param{i}")) for i in range(1, 5)]
    is_int = r.msg_id == 75
    if is_int:
        x, y, z = int(m.x), int(m.y), float(m.z)
        lat, lon = x * 1e-7, y * 1e-7
        lat_ok = x != 0 or y != 0
    else:
        x5, y6, z = float(m.param5), float(m.param6), float(m.param7)
        lat, lon = x5, y6
        lat_ok = _finite(x5, y6)
    if vehicle.p.kinematic and cmd in _FLIGHT_COMMANDS:
        vehicle.status(4, "kinematic leader: it flies its trajectory")
        return CommandResult(DENIED)
    if cmd == 400:
        if not math.isfinite(p[0]):
            vehicle.ep.reject("non_finite")
            return CommandResult(DENIED)
        if p[0] not in (0.0, 1.0):
            return CommandResult(DENIED)
        force = p[1] == FORCE_MAGIC
        ok, _ = fl.arm(force) if p[0] == 1.0 else fl.disarm(force)
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 22:  # takeoff: p7 AMSL altitude (NaN: here + MIS_TAKEOFF_ALT)
        alt = z - vehicle.p.home[2] if math.isfinite(z) else math.nan
        ok, _ = fl.takeoff(alt)
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 21:
        ok, _ = fl.set_mode(MODE_BY_NAME["LAND"])
        return CommandResult(ACCEPTED)
    if cmd == 20:
        ok, _ = fl.set_mode(MODE_BY_NAME["RTL"])
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 176:
        if not math.isfinite(p[0]):
            vehicle.ep.reject("non_finite")
            return CommandResult(DENIED)
        mode = mode_from_set_mode(int(p[0]), p[1], p[2] if math.isfinite(p[2]) else 0.0)
        if mode is None:
            vehicle.status(4, f"unknown mode: main {p[1]:g} sub {p[2]:g}")
            return CommandResult(TEMPORARILY_REJECTED)
        ok, _ = fl.set_mode(mode)
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 192:  # DO_REPOSITION: p2 bit 0 must be set
        if not math.isfinite(p[1]) or not int(p[1]) & 1:
            return CommandResult(UNSUPPORTED)
        point = np.full(3, np.nan)
        if lat_ok:
            point[0], point[1] = local_from_global(lat, lon, vehicle.p.home)
        if math.isfinite(z):
            point[2] = z - vehicle.p.home[2]
        ok, _ = fl.reposition(point)
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 300:
        mission = fl.mission
        if mission is None or not mission.valid:
            vehicle.status(2, "Mission start denied: no valid mission")
            return CommandResult(DENIED)
        ok, _ = fl.set_mode(MODE_BY_NAME["MISSION"])
        if ok and not fl.armed:
            ok, _ = fl.arm()
        return CommandResult(ACCEPTED if ok else TEMPORARILY_REJECTED)
    if cmd == 511:
        return CommandResult(vehicle.set_interval(p, z))
    if cmd == 510:
        if not math.isfinite(p[0]):
            return CommandResult(DENIED)
        return CommandResult(ACCEPTED, extra=[vehicle.interval_message(int(p[0]))])
    if cmd == 512:
        if not math.isfinite(p[0]):
            vehicle.ep.reject("non_finite")
            return CommandResult(DENIED)
        mid = int(p[0])
        return CommandResult(ACCEPTED, replies=[mid]) if vehicle.can_build(mid) else CommandResult(DENIED)
    if cmd in _LEGACY_REQUESTS:
        return CommandResult(ACCEPTED, replies=[_LEGACY_REQUESTS[cmd]])
    return CommandResult(UNSUPPORTED)
