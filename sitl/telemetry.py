"""What a SITL vehicle says about itself: telemetry streams, their rates, and small encoders.

HEARTBEAT fields and PX4 modes are in :mod:`fomuav_link.transport.px4_modes`. Streams and default intervals (changed with
MAV_CMD_SET_MESSAGE_INTERVAL; intervals are rounded to whole control steps and counted in
simulated time, phase-locked to ``k = 0``):

=====================  ======  ============================================================
 stream                 id      default
=====================  ======  ============================================================
 HEARTBEAT              0       1 s
 SYS_STATUS             1       1 s (sensors, PREARM_CHECK, battery, ``errors_comm``)
 SYSTEM_TIME            2       1 s (time_unix_usec = epoch + simulated time)
 GPS_RAW_INT            24      0.2 s (fix 3D, 10 satellites, eph 70, epv 110, as PX4 SITL)
 ATTITUDE               30      every step (roll/pitch of the applied thrust direction, yaw 0)
 DEBUG_VECT ``v_alpha`` 250     every step: the a-order velocity ``D^a x`` (m/s^a, NED,
                                float32), just before LOCAL_POSITION_NED in the same datagram
                                (what the containment controllers read)
 LOCAL_POSITION_NED     32      every step: ``x`` (m) and ``vx..vz`` = dx/dt (m/s, backward
                                difference over the step), NED, float32
 GLOBAL_POSITION_INT    33      0.1 s (flat-earth offset of x from ``sitl.home``; dx/dt)
 EXTENDED_SYS_STATE     245     0.5 s (landed state)
 HOME_POSITION          242     1 s
 BATTERY_STATUS         147     1 s (:class:`Battery`)
 MISSION_CURRENT        42      1 s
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
from fomuav_link.transport.px4_modes import CUSTOM_MODE_FAILSAFE, CUSTOM_MODE_OFFBOARD

__all__ = [
    "CUSTOM_MODE_OFFBOARD",
    "CUSTOM_MODE_FAILSAFE",
    "DEFAULT_INTERVALS_S",
    "EARTH_RADIUS_M",
    "V_ALPHA_NAME",
    "WIRE_RANGE_M",
    "VehicleSnapshot",
    "Battery",
    "attitude_from_force",
    "global_position",
    "local_from_global",
]

V_ALPHA_NAME = b"v_alpha"
EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius, for the flat-earth GLOBAL_POSITION_INT
#: the largest |x| (m, any axis) the telemetry can carry: GLOBAL_POSITION_INT's altitude is int32
#: millimetres (+-2147 km); a vehicle beyond it has diverged (the emulator ends the run so)
WIRE_RANGE_M = 2_000_000.0
_INT32 = (-(2**31), 2**31 - 1)

MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_GLOBAL_POSITION_INT = 0, 1, 33
MSG_HOME_POSITION, MSG_EXTENDED_SYS_STATE = 242, 245
MSG_AUTOPILOT_VERSION, MSG_PROTOCOL_VERSION = 148, 300
MSG_GPS_RAW_INT, MSG_BATTERY_STATUS, MSG_MISSION_CURRENT = 24, 147, 42

#: stream message id -> default interval, s (0 = every control step)
DEFAULT_INTERVALS_S: dict[int, float] = {
    MSG_HEARTBEAT: 1.0,
    MSG_SYS_STATUS: 1.0,
    codec.MSG_SYSTEM_TIME: 1.0,
    MSG_GPS_RAW_INT: 0.2,
    codec.MSG_ATTITUDE: 0.0,
    codec.MSG_DEBUG_VECT: 0.0,
    codec.MSG_LOCAL_POSITION_NED: 0.0,
    MSG_GLOBAL_POSITION_INT: 0.1,
    MSG_EXTENDED_SYS_STATE: 0.5,
    MSG_HOME_POSITION: 1.0,
    MSG_BATTERY_STATUS: 1.0,
    MSG_MISSION_CURRENT: 1.0,
    codec.MSG_NAMED_VALUE_FLOAT: 0.0,
}


@dataclass(frozen=True)
class VehicleSnapshot:
    """One vehicle at control step ``k``: position ``x`` (3,) m and a-order velocity ``v`` (3,)
    m/s^a NEU, true mass ``m_true`` kg, applied force ``u_applied`` (3,) N NEU, flags; ``xdot``
    (3,) m/s the physical velocity (backward difference over the last step; None = zeros) and
    ``contact`` (the vehicle ended the step resting on the ground)."""

    k: int
    time_boot_ms: int
    x: np.ndarray
    v: np.ndarray
    m_true: float
    u_applied: np.ndarray
    armed: bool
    failsafe: bool
    xdot: np.ndarray | None = None
    contact: bool = False

    @property
    def velocity(self) -> np.ndarray:
        """dx/dt (3,) m/s NEU."""
        return np.zeros(3) if self.xdot is None else self.xdot


class Battery:
    """A simple battery (documented model, not an electrochemical one): ``cells`` LiPo cells of
    ``capacity_mah``; current ``idle_a + a_per_n * |u_applied|`` A while armed (rotor power grows
    with thrust), 0 disarmed; cell voltage ``3.5 + 0.7 * remaining`` V (4.2 V full, 3.5 V
    empty). Integrated once per control step of ``dt`` s."""

    def __init__(
        self, dt: float, cells: int = 4, capacity_mah: float = 5000.0, idle_a: float = 0.5, a_per_n: float = 1.0
    ):
        self.dt, self.cells, self.capacity_mah = dt, cells, capacity_mah
        self.idle_a, self.a_per_n = idle_a, a_per_n
        self.consumed_mah = 0.0
        self.current_a = 0.0
        self.measured = True

    def step(self, armed: bool, u_applied) -> None:
        """One control step. A plant that does not report its applied force (NaN, a swapped FMU
        without ``u_x..z``) leaves the battery unmeasured from then on: the ``*_field`` values
        are MAVLink's "not measured" (-1, or UINT16_MAX for a voltage)."""
        u = np.asarray(u_applied, dtype=float)
        self.current_a = self.idle_a + self.a_per_n * float(np.sqrt(u @ u)) if armed else 0.0
        self.consumed_mah += self.current_a * self.dt / 3.6
        self.measured = self.measured and math.isfinite(self.consumed_mah)

    @property
    def current_field(self) -> int:
        """current_battery, cA (-1: not measured)."""
        return int(round(self.current_a * 100)) if self.measured and math.isfinite(self.current_a) else -1

    @property
    def remaining_field(self) -> int:
        """battery_remaining, % (-1: not measured)."""
        return int(round(self.remaining * 100)) if self.measured else -1

    @property
    def voltage_field(self) -> int:
        """voltage_battery, mV (UINT16_MAX: not measured)."""
        return int(round(self.voltage * 1000)) if self.measured else 65535

    @property
    def consumed_field(self) -> int:
        """current_consumed, mAh (-1: not measured)."""
        return int(self.consumed_mah) if self.measured else -1

    @property
    def remaining(self) -> float:
        """Fraction 0..1."""
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def voltage(self) -> float:
        """Pack voltage, V."""
        return self.cells * (3.5 + 0.7 * self.remaining)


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


def local_from_global(lat: float, lon: float, home: tuple[float, float, float]) -> tuple[float, float]:
    """(north, east) m of (``lat``, ``lon``) deg around ``home``: the inverse of the flat earth of
    :func:`global_position`."""
    lat0, lon0, _ = home
    north = math.radians(lat - lat0) * EARTH_RADIUS_M
    east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return north, east


def global_position(x_neu, v_neu, home: tuple[float, float, float]) -> tuple[int, int, int, int, int, int, int]:
    """GLOBAL_POSITION_INT (lat degE7, lon degE7, alt mm AMSL, relative_alt mm, vx, vy, vz cm/s
    NED) for a local position ``x_neu`` (m) around ``home`` = (lat deg, lon deg, alt m), flat earth;
    every field clamped to its wire range (latitude to the poles, longitude wrapped, int32 mm,
    int16 cm/s)."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(float(x_neu[0]) / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(float(x_neu[1]) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    up = float(x_neu[2])

    def cms(c: float) -> int:
        return int(max(-32767, min(32767, round(c * 100.0))))

    def mm(m: float) -> int:
        return int(max(_INT32[0], min(_INT32[1], round(m * 1000.0))))

    lat = max(-90.0, min(90.0, lat))  # every field inside its wire range, whatever the state
    lon = (lon + 180.0) % 360.0 - 180.0
    return (
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        mm(alt0 + up),
        mm(up),
        cms(float(v_neu[0])),
        cms(float(v_neu[1])),
        cms(-float(v_neu[2])),
    )
