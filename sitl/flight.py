"""One vehicle's flight state machine: arming, PX4 modes, the onboard autopilot, ground contact,
landed detection and auto-disarm (docs/autopilot.md).

:class:`Flight` knows no MAVLink: the vehicle endpoint (:mod:`.vehicle`) turns commands and
setpoints into calls here, and the emulator asks :meth:`Flight.force` for the force of every
step. Time is the control step ``k`` (``t = k dt``); every duration below is counted in steps.

Per step ``k`` with the vehicle state (position ``x`` m, a-order velocity ``v``, physical
velocity ``xdot`` m/s, NEU, and whether it ended the last step on the ground, ``contact``):

1. **Landed detection.** ``landed`` once in contact for ``landed_time`` s; no contact clears it
   (and counts as having taken off since arming).
2. **Auto-disarm** (PX4 COM_DISARM_LAND / COM_DISARM_PRFLT): landed for ``disarm_land`` s after a
   take-off (or in LAND), or armed ``disarm_preflight`` s on the ground without taking off.
3. **Mode progress**: TAKEOFF reached (within ``acceptance_radius``) -> HOLD; RTL climbs to
   ``rtl_alt`` above home, flies above home, lands; MISSION flies its waypoints (:mod:`.mission`).
4. **Force**: disarmed -> 0 (motors off); OFFBOARD with a direct setpoint (force, acceleration,
   attitude) -> that force, straight to the plant (what the containment controllers use);
   otherwise the autopilot (:class:`fomuav_link.control.autopilot.Autopilot`) tracks the mode's
   setpoint: OFFBOARD position / velocity / acceleration, the hold point (HOLD, POSCTL), the
   take-off point, the descent (LAND), the RTL legs, the current waypoint.

Offboard as PX4: a setpoint counts as proof of life in any mode; OFFBOARD can be entered while
the newest is younger than ``offboard_timeout`` (in lockstep the controller's per-step stream is
the barrier itself, so OFFBOARD is always available). When the stream stops, the clock calls
:meth:`enter_failsafe`: the vehicle switches to HOLD at its position (the autopilot holds it),
says so (STATUSTEXT, HEARTBEAT HOLD with system status CRITICAL); a new setpoint while in that
failsafe HOLD resumes OFFBOARD (our co-simulation's rule; PX4 stays in its failsafe mode).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from fomuav_link.control.autopilot import Autopilot, TrackingSetpoint
from fomuav_link.scenario import AutopilotSpec
from fomuav_link.transport.px4_modes import Mode

__all__ = ["FlightConfig", "Flight", "LANDED_ON_GROUND", "LANDED_IN_AIR", "LANDED_TAKEOFF", "LANDED_LANDING"]

LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6


@dataclass(frozen=True)
class FlightConfig:
    """``dt`` s; ``lockstep`` clock or not; ``boot_mode``; ``offboard_timeout`` s (PX4
    COM_OF_LOSS_T); ``ground_z`` m (None: no ground)."""

    dt: float
    lockstep: bool
    boot_mode: Mode
    offboard_timeout: float
    ground_z: float | None


class Flight:
    """Modes, arming and the autopilot of one vehicle (see the module docstring).

    Args:
        config: the fixed settings.
        spec: the autopilot's mode settings (take-off altitude, speeds, disarm times...); the
            vehicle's PX4-named parameters overwrite them live (:meth:`set_setting`).
        autopilot: the tracking law.
        say: ``say(severity, text)`` sends a STATUSTEXT.
        changed: called after every mode or arming change (the vehicle sends a HEARTBEAT).
    """

    def __init__(
        self,
        config: FlightConfig,
        spec: AutopilotSpec,
        autopilot: Autopilot,
        say: Callable[[int, str], None],
        changed: Callable[[], None],
    ):
        self.cfg = config
        self.spec = spec
        self.ap = autopilot
        self.say = say
        self.changed = changed
        self.mode = config.boot_mode
        self.armed = False
        self.failsafe = False
        self.k = 0
        self.x = np.zeros(3)
        self.home: np.ndarray | None = None
        self.hold_point: np.ndarray | None = None
        self.target: np.ndarray | None = None  # TAKEOFF / RTL leg target
        self.rtl_leg = 0
        self.contact_steps = 0
        self.landed = False
        self.took_off = False
        self.landed_since: int | None = None
        self.armed_k = 0
        self.last_setpoint_k: int | None = None
        self.offboard: TrackingSetpoint | None = None  # the newest position/velocity setpoint
        self.mission = None  # a .mission.MissionRunner, set by the vehicle
        self.mode_changes = 0
        self.auto_disarms = 0
        self.last_output = None

    # ----------------------------------------------------------------- settings

    def set_setting(self, name: str, value: float) -> None:
        """Change an :class:`AutopilotSpec` field (from a parameter) at once."""
        self.spec = replace(self.spec, **{name: value})
        if name in ("xy_speed", "up_speed", "down_speed"):
            lim = self.ap.limits
            self.ap.limits = replace(lim, **{name.split("_")[0]: value})

    def _steps(self, seconds: float) -> int:
        return int(round(seconds / self.cfg.dt))

    # ----------------------------------------------------------------- queries

    def offboard_ready(self) -> bool:
        """A setpoint stream is alive (PX4's proof of life), or the clock is lockstep, or the
        vehicle booted in OFFBOARD (a co-simulation vehicle: its controller arms, then streams)."""
        if self.cfg.lockstep or self.cfg.boot_mode is Mode.OFFBOARD:
            return True
        return (
            self.last_setpoint_k is not None
            and (self.k - self.last_setpoint_k) * self.cfg.dt < self.cfg.offboard_timeout
        )

    def prearm_failure(self) -> str | None:
        """Why arming is refused now, or None (the SYS_STATUS PREARM_CHECK bit)."""
        if self.mode is Mode.OFFBOARD and not self.offboard_ready():
            return "no offboard setpoint stream"
        if self.mode is Mode.MISSION and (self.mission is None or not self.mission.valid):
            return "no valid mission"
        if self.mode in (Mode.LAND, Mode.RTL):
            return f"cannot arm in {self.mode.name}"
        return None

    @property
    def holds_barrier(self) -> bool:
        """Lockstep waits for this vehicle's setpoints: armed in OFFBOARD, not in failsafe."""
        return self.armed and self.mode is Mode.OFFBOARD and not self.failsafe

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
        if self.landed or (not self.armed and self.contact_steps > 0):
            return LANDED_ON_GROUND
        if not self.armed:
            return LANDED_ON_GROUND if self.cfg.ground_z is not None and self.contact_steps else LANDED_IN_AIR
        if self.mode is Mode.TAKEOFF:
            return LANDED_TAKEOFF
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self.rtl_leg == 2):
            return LANDED_LANDING
        return LANDED_IN_AIR

    # ----------------------------------------------------------------- commands

    def arm(self, force: bool = False) -> tuple[bool, str]:
        """Arm (prearm checks: even ``force`` does not skip them, as PX4 for MAVLink commands)."""
        if self.armed:
            return True, "already armed"
        why = self.prearm_failure()
        if why is not None:
            self.say(SEV_CRITICAL, f"Arming denied: {why}")
            return False, why
        self.armed = True
        self.armed_k = self.k
        self.took_off = not self.landed and self.contact_steps == 0
        self.landed_since = None
        self.home = self.x.copy()
        if self.hold_point is None or self.mode is not Mode.HOLD:
            self.hold_point = self.x.copy()
        self.ap.disengage()
        self.say(SEV_INFO, "Armed")
        self.changed()
        return True, ""

    def disarm(self, force: bool = False, why: str = "Disarmed") -> tuple[bool, str]:
        """Disarm; in the air only with ``force`` (PX4: TEMPORARILY_REJECTED otherwise) -- except
        on the lockstep clock, where the co-simulation's controller is the flight code."""
        if not self.armed:
            return True, "already disarmed"
        in_air = self.cfg.ground_z is not None and not self.landed and self.contact_steps == 0
        if in_air and not force and not self.cfg.lockstep:
            self.say(SEV_CRITICAL, "Disarming denied: not landed")
            return False, "not landed"
        self.armed = False
        self.failsafe = False
        self.ap.disengage()
        if self.mode in (Mode.TAKEOFF, Mode.LAND, Mode.RTL):
            self.mode = Mode.HOLD
        self.hold_point = None
        self.say(SEV_INFO, why)
        self.changed()
        return True, ""

    def set_mode(self, mode: Mode) -> tuple[bool, str]:
        """Switch to ``mode`` (DO_SET_MODE): OFFBOARD needs a live setpoint stream, MISSION a
        valid mission."""
        if mode is Mode.OFFBOARD and not self.offboard_ready():
            self.say(SEV_CRITICAL, "Switching to Offboard denied: no setpoint stream")
            return False, "no setpoint stream"
        if mode is Mode.MISSION and (self.mission is None or not self.mission.valid):
            self.say(SEV_CRITICAL, "Switching to Mission denied: no valid mission")
            return False, "no valid mission"
        if mode is Mode.TAKEOFF:
            return self.takeoff(math.nan)
        if mode in (Mode.HOLD, Mode.POSCTL) and self.mode is not mode:
            self.hold_point = self.x.copy()
        if mode is Mode.RTL:
            if self.home is None:
                return False, "no home"
            self.rtl_leg, self.target = 0, None
        if mode is Mode.MISSION:
            self.mission.start(self.x)
        self._switch(mode)
        return True, ""

    def takeoff(self, altitude: float) -> tuple[bool, str]:
        """AUTO.TAKEOFF to ``altitude`` m (NEU z). NaN, or a point not above the vehicle (a client
        that sends a relative altitude where PX4 wants AMSL), means here + ``takeoff_alt``, as
        PX4's navigator does. Works disarmed (QGroundControl sends take-off, then arms)."""
        if math.isnan(altitude) or altitude <= self.x[2]:
            altitude = self.x[2] + self.spec.takeoff_alt
            self.say(SEV_INFO, f"Using default takeoff altitude: {self.spec.takeoff_alt:.2f} m")
        self.target = np.array([self.x[0], self.x[1], altitude])
        self._switch(Mode.TAKEOFF)
        return True, ""

    def reposition(self, point: np.ndarray) -> tuple[bool, str]:
        """DO_REPOSITION: HOLD at ``point`` (3,) m NEU (NaN components: here)."""
        p = np.where(np.isfinite(point), point, self.x)
        self.hold_point = p
        self._switch(Mode.HOLD)
        return True, ""

    def _switch(self, mode: Mode) -> None:
        if mode is not self.mode:
            self.mode = mode
            self.mode_changes += 1
            self.say(SEV_INFO, f"mode {mode.name}")
        self.failsafe = False
        self.changed()

    # ----------------------------------------------------------------- setpoints

    def setpoint_received(self, k: int, tracking: TrackingSetpoint | None) -> None:
        """A valid offboard setpoint arrived at step ``k`` (proof of life; ``tracking`` for a
        position/velocity/acceleration setpoint flown by the autopilot, None for a direct one)."""
        self.last_setpoint_k = k
        if tracking is not None:
            self.offboard = tracking
        if self.failsafe and self.armed:
            self.failsafe = False
            self.mode = Mode.OFFBOARD
            self.say(SEV_INFO, "failsafe cleared: setpoints resumed")
            self.changed()

    def enter_failsafe(self, why: str) -> None:
        """Offboard setpoints lost: HOLD here (the autopilot holds position), CRITICAL."""
        if self.failsafe or not self.armed:
            return
        self.failsafe = True
        self.mode = Mode.HOLD
        self.hold_point = self.x.copy()
        self.ap.disengage()
        self.say(SEV_CRITICAL, f"failsafe: {why}; HOLD"[:50])
        self.changed()

    # ----------------------------------------------------------------- stepping

    def observe(self, k: int, x: np.ndarray, contact: bool) -> None:
        """The state at step ``k``: landed detection, auto-disarm, mode progress."""
        self.k = k
        self.x = np.asarray(x, dtype=float)
        if self.home is None:
            self.home = self.x.copy()
        self.contact_steps = self.contact_steps + 1 if contact else 0
        was = self.landed
        self.landed = self.contact_steps >= max(1, self._steps(self.spec.landed_time))
        if not contact and self.armed and not self.took_off:
            self.took_off = True
        if self.landed and not was:
            self.landed_since = k
        if not self.landed:
            self.landed_since = None
        if self.armed:
            self._auto_disarm(k)
        if self.armed:
            self._progress()

    def _auto_disarm(self, k: int) -> None:
        sp = self.spec
        if self.landed and self.landed_since is not None:
            if (self.took_off or self.mode is Mode.LAND) and self.mode is not Mode.MISSION:
                if k - self.landed_since >= self._steps(sp.disarm_land):
                    self.auto_disarms += 1
                    self.disarm(force=True, why="Disarmed by landing")
                    return
        if self.contact_steps > 0 and not self.took_off and self.mode is not Mode.TAKEOFF:
            if sp.disarm_preflight > 0 and k - self.armed_k >= self._steps(sp.disarm_preflight):
                self.auto_disarms += 1
                self.disarm(force=True, why="Disarmed: no takeoff")

    def _progress(self) -> None:
        r = self.spec.acceptance_radius
        if self.mode is Mode.TAKEOFF and self.target is not None:
            if abs(self.x[2] - self.target[2]) < r:
                self.hold_point = self.target.copy()
                self._switch(Mode.HOLD)
                self.say(SEV_INFO, "Takeoff done")
        elif self.mode is Mode.RTL and self.home is not None:
            h = self.home
            alt = max(self.x[2], h[2] + self.spec.rtl_alt) if self.rtl_leg == 0 and self.target is None else None
            if self.rtl_leg == 0:
                if self.target is None:
                    self.target = np.array([self.x[0], self.x[1], alt])
                if abs(self.x[2] - self.target[2]) < r:
                    self.rtl_leg = 1
                    self.target = np.array([h[0], h[1], self.target[2]])
            elif self.rtl_leg == 1 and math.hypot(self.x[0] - h[0], self.x[1] - h[1]) < r:
                self.rtl_leg = 2
        elif self.mode is Mode.MISSION and self.mission is not None:
            self.mission.progress(self.x)
            item = self.mission.current_item
            if self.mission.finished or item is None:
                self.hold_point = self.x.copy()
                self._switch(Mode.HOLD)
            elif item.command == 21:  # NAV_LAND
                self.mission.active = False
                self._switch(Mode.LAND)
            elif item.command == 20:  # NAV_RETURN_TO_LAUNCH
                self.mission.active = False
                self.rtl_leg, self.target = 0, None
                self._switch(Mode.RTL)

    def _tracking(self) -> TrackingSetpoint:
        x = self.x
        if self.mode is Mode.OFFBOARD:
            if self.offboard is not None:
                return self.offboard
            return TrackingSetpoint.hold(self.hold_point if self.hold_point is not None else x)
        if self.mode is Mode.TAKEOFF and self.target is not None:
            return TrackingSetpoint.hold(self.target)
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self.rtl_leg == 2):
            return self._descend()
        if self.mode is Mode.RTL and self.target is not None:
            return TrackingSetpoint.hold(self.target)
        if self.mode is Mode.MISSION and self.mission is not None and self.mission.current_point is not None:
            return TrackingSetpoint.hold(self.mission.current_point)
        if self.hold_point is None:
            self.hold_point = x.copy()
        return TrackingSetpoint.hold(self.hold_point)

    def _descend(self) -> TrackingSetpoint:
        """Straight down at the land speed, the reference ending half a metre below the ground."""
        p = self.ap.p_ref if self.ap.engaged else self.x
        floor = (self.cfg.ground_z if self.cfg.ground_z is not None else -math.inf) - 0.5
        xy = self.home[:2] if (self.mode is Mode.RTL and self.home is not None) else p[:2]
        down = self.spec.land_speed
        vel = np.array([math.nan, math.nan, -down if p[2] > floor else 0.0])
        return TrackingSetpoint(np.array([xy[0], xy[1], math.nan]), vel, np.full(3, math.nan))

    def force(self, x: np.ndarray, v: np.ndarray, direct: np.ndarray | None) -> np.ndarray:
        """The force (3,) N NEU over the current step: 0 disarmed, the direct setpoint in
        OFFBOARD when there is one, else the autopilot's output."""
        if not self.armed:
            if self.ap.engaged:
                self.ap.disengage()
            return np.zeros(3)
        if self.mode is Mode.OFFBOARD and direct is not None and not self.failsafe:
            if self.ap.engaged:
                self.ap.disengage()
            return direct
        out = self.ap.step(x, v, self._tracking())
        self.last_output = out
        return out.u_c
