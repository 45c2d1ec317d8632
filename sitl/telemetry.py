"""What a SITL vehicle says about itself: HEARTBEAT modes, telemetry streams and their rates.

HEARTBEAT: ``type`` MAV_TYPE_QUADROTOR (2), ``autopilot`` MAV_AUTOPILOT_PX4 (12) so that ground
stations and MAVSDK decode the flight mode from ``custom_mode`` with PX4's encoding
(``main_mode << 16 | sub_mode << 24``):

===========================  ==========  ==============================================
 ``custom_mode``              value       meaning
===========================  ==========  ==============================================
 :data:`CUSTOM_MODE_OFFBOARD` 393216      PX4 OFFBOARD (main 6): normal, setpoints in control
 :data:`CUSTOM_MODE_FAILSAFE` 50593792    PX4 AUTO.LOITER "Hold" (main 4, sub 3): failsafe,
                                          hover thrust ``m_u g e3`` (no valid setpoint in time)
===========================  ==========  ==============================================

``base_mode`` = CUSTOM_MODE_ENABLED | GUIDED_ENABLED, plus SAFETY_ARMED (128) when armed;
``system_status`` STANDBY (disarmed), ACTIVE (armed) or CRITICAL (failsafe).

Streams and default intervals (changed with MAV_CMD_SET_MESSAGE_INTERVAL; intervals are rounded
to whole control steps and counted in simulated time, phase-locked to ``k = 0``):

=====================  ======  ============================================================
 stream                 id      default
=====================  ======  ============================================================
 HEARTBEAT              0       1 s
 SYS_STATUS             1       1 s (``errors_comm`` = messages rejected so far, saturated)
 SYSTEM_TIME            2       1 s (time_unix_usec = epoch + simulated time)
 ATTITUDE               30      every step (roll/pitch of the applied thrust direction, yaw 0)
 LOCAL_POSITION_NED     32      every step (x and the a-order velocity v, NED, float32)
 GLOBAL_POSITION_INT    33      0.1 s (flat-earth offset of x from the home position)
 EXTENDED_SYS_STATE     245     1 s (ON_GROUND when disarmed, IN_AIR when armed)
 HOME_POSITION          242     1 s
 NAMED_VALUE_FLOAT      251     every step, name ``m_true``: true total mass, kg
=====================  ======  ============================================================

All frames due at one step go out in one UDP datagram (back to back, as MAVLink allows).
A NAMED_VALUE_INT ``rejected`` (total refused messages) and a STATUSTEXT listing the reasons go
out at most once a second of wall time when the counters changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fomuav_link.transport import mavlink_codec as codec

__all__ = [
    "CUSTOM_MODE_OFFBOARD",
    "CUSTOM_MODE_FAILSAFE",
    "MAV_TYPE_QUADROTOR",
    "MAV_AUTOPILOT_PX4",
    "DEFAULT_INTERVALS_S",
    "EARTH_RADIUS_M",
    "VehicleSnapshot",
    "heartbeat_fields",
    "attitude_from_force",
    "global_position",
]

PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD, PX4_SUB_AUTO_LOITER = 4, 6, 3
CUSTOM_MODE_OFFBOARD = PX4_MAIN_OFFBOARD << 16
CUSTOM_MODE_FAILSAFE = (PX4_MAIN_AUTO << 16) | (PX4_SUB_AUTO_LOITER << 24)
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
_BASE_MODE = 1 | 8  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED
_ARMED = 128
_STANDBY, _ACTIVE, _CRITICAL = 3, 4, 5
EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius, for the flat-earth GLOBAL_POSITION_INT

MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_GLOBAL_POSITION_INT = 0, 1, 33
MSG_HOME_POSITION, MSG_EXTENDED_SYS_STATE = 242, 245
MSG_AUTOPILOT_VERSION = 148

#: stream message id -> default interval, s (0 = every control step)
DEFAULT_INTERVALS_S: dict[int, float] = {
    MSG_HEARTBEAT: 1.0,
    MSG_SYS_STATUS: 1.0,
    codec.MSG_SYSTEM_TIME: 1.0,
    codec.MSG_ATTITUDE: 0.0,
    codec.MSG_LOCAL_POSITION_NED: 0.0,
    MSG_GLOBAL_POSITION_INT: 0.1,
    MSG_EXTENDED_SYS_STATE: 1.0,
    MSG_HOME_POSITION: 1.0,
    codec.MSG_NAMED_VALUE_FLOAT: 0.0,
}


@dataclass(frozen=True)
class VehicleSnapshot:
    """One vehicle at control step ``k``: position ``x`` (3,) m and a-order velocity ``v`` (3,)
    m/s^a NEU, true mass ``m_true`` kg, applied force ``u_applied`` (3,) N NEU, flags."""

    k: int
    time_boot_ms: int
    x: np.ndarray
    v: np.ndarray
    m_true: float
    u_applied: np.ndarray
    armed: bool
    failsafe: bool


def heartbeat_fields(armed: bool, failsafe: bool) -> tuple[int, int, int, int, int, int]:
    """HEARTBEAT (type, autopilot, base_mode, custom_mode, system_status, mavlink_version)."""
    base = _BASE_MODE | (_ARMED if armed else 0)
    custom = CUSTOM_MODE_FAILSAFE if failsafe else CUSTOM_MODE_OFFBOARD
    status = _CRITICAL if failsafe else (_ACTIVE if armed else _STANDBY)
    return MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base, custom, status, 3


def attitude_from_force(u_neu) -> tuple[float, float]:
    """(roll, pitch) rad, yaw 0, of a body whose thrust axis (-z body, FRD) points along ``u_neu``
    (3,) N NEU; level for zero force. ZYX Euler angles: body z in NED is
    ``(sin(pitch) cos(roll), -sin(roll), cos(pitch) cos(roll))``."""
    fx, fy, fz = float(u_neu[0]), float(u_neu[1]), -float(u_neu[2])  # NED
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if n == 0.0 or not math.isfinite(n):
        return 0.0, 0.0
    dx, dy, dz = fx / n, fy / n, fz / n
    roll = math.asin(max(-1.0, min(1.0, dy)))
    pitch = math.atan2(-dx, -dz)
    return roll, pitch


def global_position(x_neu, v_neu, home: tuple[float, float, float]) -> tuple[int, int, int, int, int, int, int]:
    """GLOBAL_POSITION_INT (lat degE7, lon degE7, alt mm AMSL, relative_alt mm, vx, vy, vz cm/s
    NED) for a local position ``x_neu`` (m) around ``home`` = (lat deg, lon deg, alt m), flat earth."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(float(x_neu[0]) / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(float(x_neu[1]) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    up = float(x_neu[2])

    def cms(c: float) -> int:
        return int(max(-32767, min(32767, round(c * 100.0))))

    return (
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round((alt0 + up) * 1000.0)),
        int(round(up * 1000.0)),
        cms(float(v_neu[0])),
        cms(float(v_neu[1])),
        cms(-float(v_neu[2])),
    )
