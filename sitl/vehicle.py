"""One SITL vehicle's MAVLink side: commands, setpoints, failsafe flag, telemetry streams.

A :class:`VehicleEndpoint` owns one :class:`~fomuav_link.transport.mavlink_endpoint.MavlinkEndpoint`
(system id ``vehicle_id + 1``, component 1) but no physics and no clock: the emulator
(:mod:`sitl.emulator`) tells it the current step, hands it what the socket received, asks it for
the commanded force and tells it what the plant did. Everything it refuses is counted in
``endpoint.rejected`` under the endpoint's reasons (framing, CRC, signing) and these:

    wrong_target      target_system not ours (nor 0) or target_component not 1 (nor 0)
    disarmed          a setpoint while disarmed
    wrong_step        (lockstep) a setpoint stamped for another step than the current one
    after_end         a setpoint after the last step (``k = steps``): nothing left to control
    bad_frame         SET_POSITION_TARGET_LOCAL_NED not in MAV_FRAME_LOCAL_NED
    unsupported_mask  acceleration (or attitude/thrust) ignored by the type mask
    non_finite        NaN/Inf in a used field (setpoints, and param1/param2 of the commands we handle)
    out_of_range      |u_c| > 1e4 N, thrust outside [0, 1], quaternion norm outside [0.5, 2]
    internal_error    a handler raised (a bug; the message is dropped, a STATUSTEXT says so)

Valid MAVLink messages it does not act on (a ground station's HEARTBEAT, PARAM requests, ...)
are counted in ``ignored`` by type, not refused.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.errors import report_internal
from fomuav_link.timebase import time_boot_ms
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint, Received

from . import telemetry as tm
from .setpoints import SetpointDecoder

__all__ = ["VehicleParams", "VehicleEndpoint", "VEHICLE_REJECT_REASONS"]

VEHICLE_REJECT_REASONS = (
    "wrong_target",
    "disarmed",
    "wrong_step",
    "after_end",
    "bad_frame",
    "unsupported_mask",
    "non_finite",
    "out_of_range",
    "internal_error",
)

MAV_CMD_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
MAV_CMD_DO_SET_MODE = 176
RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED = 0, 2, 3
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6
_SENSORS = 1 | 2 | 4 | 8 | 32  # gyro, accel, mag, baro, GPS: present, enabled, healthy
_CAPABILITIES = 8192 | 128 | 64 | 256  # MAVLINK2, SET_POSITION_TARGET_LOCAL_NED, SET_ATTITUDE_TARGET, COMMAND_INT
_COMMAND_NAMES = {
    MAV_CMD_ARM_DISARM: "arm_disarm",
    MAV_CMD_SET_MESSAGE_INTERVAL: "set_message_interval",
    MAV_CMD_REQUEST_MESSAGE: "request_message",
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "request_autopilot_capabilities",
    MAV_CMD_DO_SET_MODE: "do_set_mode",
}


@dataclass(frozen=True)
class VehicleParams:
    """What one vehicle's link needs to know: global ``vehicle_id`` (system id = id + 1), the
    autopilot's airframe mass ``m_u`` kg, ``g`` m/s^2, ``max_thrust`` N, control step ``dt`` s,
    ``home`` (lat deg, lon deg, alt m), ``epoch_us`` of simulated t = 0 (SYSTEM_TIME),
    ``lockstep`` clock or not."""

    vehicle_id: int
    m_u: float
    g: float
    max_thrust: float
    dt: float
    home: tuple[float, float, float]
    epoch_us: int
    lockstep: bool

    @property
    def system_id(self) -> int:
        return self.vehicle_id + 1


class VehicleEndpoint:
    """The MAVLink state machine of one vehicle (see the module docstring)."""

    def __init__(self, params: VehicleParams, endpoint: MavlinkEndpoint):
        self.p = params
        self.ep = endpoint
        self.decoder = SetpointDecoder(params.m_u, params.g, params.max_thrust)
        self.hover = np.array([0.0, 0.0, params.m_u * params.g])
        self.armed = False
        self.failsafe = False
        self.pending: np.ndarray | None = None  # lockstep: the setpoint for the current step
        self.latest: np.ndarray | None = None  # realtime: the newest valid setpoint
        self.latest_k = 0  # realtime: step at which `latest` arrived (or control started)
        self.k = 0
        self.snapshot: tm.VehicleSnapshot | None = None
        self.periods = {mid: self._period(s) for mid, s in tm.DEFAULT_INTERVALS_S.items()}
        self.setpoints_accepted = 0
        self.setpoints_replaced = 0
        self.failsafe_entries = 0
        self.failsafe_steps = 0
        self.commands: Counter[str] = Counter()
        self.ignored: Counter[str] = Counter()
        self.statustexts = 0
        self._last_heartbeat_wall = -1e9
        self._last_expiry_wall = -1e9
        self._reported_total = 0
        self._last_report_wall = -1e9

    # ----------------------------------------------------------------- helpers

    def _period(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.p.dt)))

    def time_boot_ms(self, k: int) -> int:
        return time_boot_ms(k, self.p.dt)

    def _targets_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.p.system_id) and target_component in (0, 1)

    @property
    def holds_barrier(self) -> bool:
        """Armed and not in failsafe: the lockstep waits for this vehicle's setpoint."""
        return self.armed and not self.failsafe

    # ----------------------------------------------------------------- receiving

    def handle(self, messages: list[Received], k: int, finished: bool = False) -> None:
        """Act on received messages while the vehicle sits at step ``k``."""
        self.k = k
        for r in messages:
            mid = r.msg_id
            try:
                if mid == codec.MSG_SET_POSITION_TARGET_LOCAL_NED or mid == codec.MSG_SET_ATTITUDE_TARGET:
                    self._setpoint(r, k, finished)
                elif mid == codec.MSG_COMMAND_LONG or mid == codec.MSG_COMMAND_INT:
                    self._command(r)
                else:
                    self.ignored[r.name] += 1
            except Exception as exc:  # a bug or a message shape we did not foresee: never fatal
                self.ep.reject("internal_error")
                report_internal(f"vehicle {self.p.vehicle_id} handling {r.name}", exc)
                self.status(SEV_WARNING, f"internal error on {r.name}: {type(exc).__name__}"[:50])

    def _setpoint(self, r: Received, k: int, finished: bool) -> None:
        m = r.msg
        if not self._targets_us(m.target_system, m.target_component):
            self.ep.reject("wrong_target")
            return
        if not self.armed:
            self.ep.reject("disarmed")
            return
        if r.msg_id == codec.MSG_SET_POSITION_TARGET_LOCAL_NED:
            u, reason = self.decoder.position_target(m)
        else:
            u, reason = self.decoder.attitude_target(m)
        if reason is not None:
            self.ep.reject(reason)
            return
        if finished:
            self.ep.reject("after_end")
            return
        if self.p.lockstep:
            if m.time_boot_ms != self.time_boot_ms(k):
                self.ep.reject("wrong_step")
                return
            if self.pending is not None:
                self.setpoints_replaced += 1
            self.pending = u
        else:
            self.latest = u
            self.latest_k = k
        self.setpoints_accepted += 1
        if self.failsafe:
            self.failsafe = False
            self.status(SEV_INFO, "failsafe cleared: setpoints resumed")
            self.send_heartbeat()

    def _command(self, r: Received) -> None:
        m = r.msg
        if not self._targets_us(m.target_system, m.target_component):
            self.ep.reject("wrong_target")
            return
        cmd = int(m.command)
        p1, p2 = float(m.param1), float(m.param2)
        if not (math.isfinite(p1) and math.isfinite(p2)) and cmd in _COMMAND_NAMES:
            self.ep.reject("non_finite")  # the parameters we read must be numbers
            return
        name = _COMMAND_NAMES.get(cmd, f"unsupported_{cmd}")
        self.commands[name] += 1
        result = RESULT_ACCEPTED
        reply = None
        if cmd == MAV_CMD_ARM_DISARM:
            self._arm(p1 >= 0.5)
        elif cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(int(p1), p2)
        elif cmd == MAV_CMD_REQUEST_MESSAGE:
            reply = self.build(int(p1))
            result = RESULT_ACCEPTED if reply is not None else RESULT_UNSUPPORTED
        elif cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            reply = self.build(tm.MSG_AUTOPILOT_VERSION)
        elif cmd == MAV_CMD_DO_SET_MODE:  # we only fly offboard
            custom_main = int(p2)
            result = RESULT_ACCEPTED if (int(p1) & 1) and custom_main == tm.PX4_MAIN_OFFBOARD else RESULT_DENIED
        else:
            result = RESULT_UNSUPPORTED
        self.ep.send(self.ep.mav.command_ack_encode(cmd, result, 0, 0, r.sysid, r.compid), to=r.addr)
        if reply is not None:
            self.ep.send(reply, to=r.addr)

    def _arm(self, arm: bool) -> None:
        if arm != self.armed:
            self.armed = arm
            self.status(SEV_INFO, "armed" if arm else "disarmed")
            if not arm:
                self.pending = None
                self.failsafe = False
            self.send_heartbeat()

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        if msg_id not in tm.DEFAULT_INTERVALS_S:
            return RESULT_UNSUPPORTED
        if interval_us < 0:
            self.periods[msg_id] = 0  # disabled
        elif interval_us == 0:
            self.periods[msg_id] = self._period(tm.DEFAULT_INTERVALS_S[msg_id])
        else:
            self.periods[msg_id] = self._period(interval_us * 1e-6)
        return RESULT_ACCEPTED

    # ----------------------------------------------------------------- control

    def command_force(self) -> np.ndarray:
        """The force (3,) N NEU to apply over the current step: the setpoint, hover thrust in
        failsafe, zero (motors off) when disarmed."""
        if not self.armed:
            return np.zeros(3)
        if self.failsafe:
            self.failsafe_steps += 1
            return self.hover
        u = self.pending if self.p.lockstep else self.latest
        return self.hover if u is None else u

    def enter_failsafe(self, why: str) -> None:
        """Switch to hover thrust until a valid setpoint comes; flagged in HEARTBEAT and STATUSTEXT."""
        if self.failsafe or not self.armed:
            return
        self.failsafe = True
        self.failsafe_entries += 1
        self.status(SEV_CRITICAL, f"failsafe: {why}; hover thrust"[:50])
        self.send_heartbeat()

    def begin_step(self, snapshot: tm.VehicleSnapshot) -> None:
        """Enter step ``snapshot.k``: forget the old setpoint (lockstep) and send the due telemetry."""
        self.k = snapshot.k
        self.snapshot = snapshot
        self.pending = None
        self.send_telemetry(full=False)

    # ----------------------------------------------------------------- sending

    def status(self, severity: int, text: str) -> None:
        """STATUSTEXT to every destination."""
        self.statustexts += 1
        self.ep.send(self.ep.mav.statustext_encode(severity, text.encode()[:50]))

    def send_heartbeat(self) -> None:
        self._last_heartbeat_wall = time.monotonic()
        self.ep.send(self.ep.mav.heartbeat_encode(*tm.heartbeat_fields(self.armed, self.failsafe)))

    def send_telemetry(self, full: bool) -> None:
        """Send the streams due at the current step (``full``: every enabled stream, as when
        re-sending while the lockstep waits), all frames of the step in one datagram."""
        k = self.snapshot.k
        ep = self.ep
        frames = []
        for mid, period in self.periods.items():
            if period and (full or k % period == 0):
                if mid == tm.MSG_HEARTBEAT:
                    self._last_heartbeat_wall = time.monotonic()
                if mid in codec.HOT_MESSAGES:
                    frames.append(ep.pack_hot(mid, self._hot_values(mid)))
                else:
                    frames.append(ep.pack(self.build(mid)))
        ep.send_frames(frames)

    def _hot_values(self, mid: int) -> tuple:
        s = self.snapshot
        ms = s.time_boot_ms
        if mid == codec.MSG_LOCAL_POSITION_NED:  # NEU -> NED: z -> -z (exact, as wire.neu_to_ned)
            x0, x1, x2 = s.x.tolist()
            v0, v1, v2 = s.v.tolist()
            return (ms, x0, x1, -x2, v0, v1, -v2)
        if mid == codec.MSG_ATTITUDE:
            roll, pitch = tm.attitude_from_force(s.u_applied if s.k > 0 else self.hover)
            return (ms, roll, pitch, 0.0, 0.0, 0.0, 0.0)
        if mid == codec.MSG_NAMED_VALUE_FLOAT:
            return (ms, b"m_true", s.m_true)
        return (self.p.epoch_us + int(round(s.k * self.p.dt * 1e6)), ms)  # SYSTEM_TIME

    def build(self, mid: int):
        """The pymavlink message ``mid`` describing the vehicle now, or None if unsupported."""
        s, mav = self.snapshot, self.ep.mav
        if mid in codec.HOT_MESSAGES and mid in tm.DEFAULT_INTERVALS_S:
            return mavlink2.mavlink_map[mid](*self._hot_values(mid))
        if mid == tm.MSG_HEARTBEAT:
            return mav.heartbeat_encode(*tm.heartbeat_fields(self.armed, self.failsafe))
        if mid == tm.MSG_SYS_STATUS:
            errors = min(sum(self.ep.rejected.values()), 65535)
            return mav.sys_status_encode(_SENSORS, _SENSORS, _SENSORS, 0, 65535, -1, -1, 0, errors, 0, 0, 0, 0)
        if mid == tm.MSG_GLOBAL_POSITION_INT:
            lat, lon, alt, rel, vx, vy, vz = tm.global_position(s.x, s.v, self.p.home)
            return mav.global_position_int_encode(s.time_boot_ms, lat, lon, alt, rel, vx, vy, vz, 65535)
        if mid == tm.MSG_EXTENDED_SYS_STATE:
            return mav.extended_sys_state_encode(0, 2 if self.armed else 1)
        if mid == tm.MSG_HOME_POSITION:
            lat, lon, alt = self.p.home
            return mav.home_position_encode(
                int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0
            )
        if mid == tm.MSG_AUTOPILOT_VERSION:
            zeros8 = [0] * 8
            return mav.autopilot_version_encode(
                _CAPABILITIES, 0x00010000, 0, 0, 0, zeros8, zeros8, zeros8, 0, 0, self.p.system_id
            )
        return None

    def housekeeping(self, now: float) -> None:
        """Wall-clock duties: HEARTBEAT at least once a second, drop silent peers, report counters."""
        if now - self._last_heartbeat_wall >= 1.0 and self.snapshot is not None:
            self.send_heartbeat()
        if now - self._last_expiry_wall >= 1.0:
            self._last_expiry_wall = now
            self.ep.expire_peers(now)
        total = sum(self.ep.rejected.values())
        if total != self._reported_total and now - self._last_report_wall >= 1.0:
            self._reported_total = total
            self._last_report_wall = now
            ms = self.time_boot_ms(self.k)
            self.ep.send(self.ep.mav.named_value_int_encode(ms, b"rejected", min(total, 2**31 - 1)))
            parts = ", ".join(f"{r} {n}" for r, n in self.ep.rejected.most_common())
            self.status(SEV_WARNING, f"rejected {total}: {parts}"[:50])
