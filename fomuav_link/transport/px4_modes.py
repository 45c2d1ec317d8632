"""PX4 flight modes as the vehicle shows them: HEARTBEAT ``custom_mode`` / ``base_mode`` and the
DO_SET_MODE decoding (PX4-NOTES section 2 and 3).

``custom_mode = main << 16 | sub << 24`` (PX4's ``px4_custom_mode``). The modes this vehicle flies:

=============  ====  ===  ===========  =========  =============================================
 mode           main  sub  custom_mode  base_mode  what the onboard autopilot does
                                        (dis/arm)
=============  ====  ===  ===========  =========  =============================================
 POSCTL         3     0    196608       81 / 209   holds position (no stick input in SITL)
 HOLD           4     3    50593792     29 / 157   AUTO.LOITER: holds the hold point
 TAKEOFF        4     2    33816576     29 / 157   climbs to the take-off point, then HOLD
 MISSION        4     4    67371008     29 / 157   flies the uploaded waypoints
 RTL            4     5    84148224     29 / 157   climbs, returns above home, lands
 LAND           4     6    100925440    29 / 157   descends at the land speed, disarms landed
 OFFBOARD       6     0    393216       17 / 145   external setpoints (position, velocity,
                                                   acceleration, force, attitude)
=============  ====  ===  ===========  =========  =============================================

``base_mode``: CUSTOM_MODE_ENABLED (1) always, SAFETY_ARMED (128) when armed, AUTO modes add
AUTO (4) + GUIDED (8) + STABILIZE (16), POSCTL adds MANUAL_INPUT (64) + STABILIZE, OFFBOARD
adds STABILIZE -- PX4's values. ``system_status``: STANDBY (3) disarmed and armable, UNINIT (0)
disarmed with a failing check, ACTIVE (4) armed, CRITICAL (5) armed after a failsafe.
"""

from __future__ import annotations

import enum

__all__ = [
    "Mode",
    "MAV_TYPE_QUADROTOR",
    "MAV_AUTOPILOT_PX4",
    "heartbeat_fields",
    "mode_from_custom",
    "mode_from_set_mode",
    "MODE_BY_NAME",
    "CUSTOM_MODE_OFFBOARD",
    "CUSTOM_MODE_FAILSAFE",
]

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
_CUSTOM, _STABILIZE, _GUIDED, _AUTO, _MANUAL, _ARMED = 1, 16, 8, 4, 64, 128
_UNINIT, _STANDBY, _ACTIVE, _CRITICAL = 0, 3, 4, 5


class Mode(enum.Enum):
    """A PX4 mode: ``(main, sub)``."""

    POSCTL = (3, 0)
    HOLD = (4, 3)
    TAKEOFF = (4, 2)
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    OFFBOARD = (6, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def base_mode(self) -> int:
        """``base_mode`` while disarmed (add 128 when armed)."""
        main = self.value[0]
        if main == 4:
            return _CUSTOM | _AUTO | _GUIDED | _STABILIZE
        if main == 3:
            return _CUSTOM | _MANUAL | _STABILIZE
        return _CUSTOM | _STABILIZE

    @property
    def is_auto(self) -> bool:
        return self.value[0] == 4


MODE_BY_NAME = {m.name: m for m in Mode}
_BY_MAIN_SUB = {m.value: m for m in Mode}


def heartbeat_fields(mode: Mode, armed: bool, armable: bool, critical: bool) -> tuple[int, int, int, int, int, int]:
    """HEARTBEAT (type, autopilot, base_mode, custom_mode, system_status, mavlink_version)."""
    base = mode.base_mode | (_ARMED if armed else 0)
    if armed:
        status = _CRITICAL if critical else _ACTIVE
    else:
        status = _STANDBY if armable else _UNINIT
    return MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base, mode.custom_mode, status, 3


def mode_from_custom(main: int, sub: int) -> Mode | None:
    """The mode of PX4 ``(main, sub)``; ALTCTL (2) counts as POSCTL (no stick input here), a main
    mode given with sub 0 where PX4 has sub-modes (AUTO) means AUTO.LOITER; None if unknown."""
    if main == 2:
        return Mode.POSCTL
    if main == 4 and sub == 0:
        return Mode.HOLD
    if main == 3:
        return Mode.POSCTL
    return _BY_MAIN_SUB.get((main, sub))


def mode_from_set_mode(base_mode: int, main: float, sub: float) -> Mode | None:
    """The mode asked for by DO_SET_MODE ``(p1 base_mode, p2 main, p3 sub)`` (or SET_MODE with the
    u32 unpacked): with CUSTOM_MODE_ENABLED, PX4's main/sub; without, AUTO -> MISSION and
    MANUAL + GUIDED -> POSCTL (PX4's rule). None if unknown."""
    if base_mode & _CUSTOM:
        if main != main or sub != sub:  # NaN
            return None
        return mode_from_custom(int(main), int(sub) if sub == sub else 0)
    if base_mode & _AUTO:
        return Mode.MISSION
    if base_mode & _MANUAL and base_mode & _GUIDED:
        return Mode.POSCTL
    return None


CUSTOM_MODE_OFFBOARD = Mode.OFFBOARD.custom_mode
CUSTOM_MODE_FAILSAFE = Mode.HOLD.custom_mode  # the offboard-loss failsafe holds position in HOLD
