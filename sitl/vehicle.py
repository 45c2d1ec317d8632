"""One SITL vehicle's MAVLink side: commands, setpoints, parameters, flight modes, telemetry.

A :class:`VehicleEndpoint` owns one :class:`~fomuav_link.transport.mavlink_endpoint.MavlinkEndpoint`
(system id ``vehicle_id + 1``, component 1) and the vehicle's :class:`~.flight.Flight` (modes,
arming, onboard autopilot, landed detection) but no physics and no clock: the emulator
(:mod:`sitl.emulator`) tells it the current step, hands it what the socket received, asks it for
the force to apply and tells it what the plant did. Commands are in :mod:`.commands`,
parameters in :mod:`.params`, missions in :mod:`.mission`. Everything it refuses is counted in
``endpoint.rejected`` under the endpoint's reasons (framing, CRC, signing) and these:

    wrong_target      target_system not ours (nor 0) or target_component not 1 (nor 0): no ACK
    wrong_step        (lockstep) a setpoint stamped for another step than the current one
    after_end         a setpoint after the last step (``k = steps``): nothing left to control
    bad_frame         a setpoint in a frame we do not fly
    unsupported_mask  a type mask that asks for nothing we track (yaw alone, attitude ignored)
    non_finite        NaN/Inf where a number is needed (setpoints, used command parameters)
    out_of_range      |u_c| > 1e4 N, thrust outside [0, 1], quaternion norm outside [0.5, 2],
                      |position| > 1e6 m, |velocity| or |acceleration| > 100
    param_*           a refused PARAM_SET (:data:`.params.REFUSE_REASONS`)
    internal_error    a handler raised (a bug; the message is dropped, a STATUSTEXT says so)

Valid MAVLink messages it does not act on (REQUEST_DATA_STREAM, FTP, ...) are counted in
``ignored`` by type, not refused.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.control.autopilot import Autopilot, AutopilotLimits, TrackingSetpoint
from fomuav_link.errors import report_internal
from fomuav_link.scenario import AutopilotSpec, ControllerSpec
from fomuav_link.timebase import staggered, time_boot_ms
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint, Received
from fomuav_link.transport.message_kinds import is_control, message_kind
from fomuav_link.transport.px4_modes import Mode, heartbeat_fields, mode_from_set_mode

from . import telemetry as tm
from .commands import COMMAND_NAMES, execute
from .flight import Flight, FlightConfig
from .mission import MissionServer
from .params import ParamTable
from .peers import PeerLedger
from .setpoints import SetpointDecoder
from .vehicle_params import PlantAccess, vehicle_parameters

__all__ = ["VehicleParams", "VehicleEndpoint", "VEHICLE_REJECT_REASONS"]

VEHICLE_REJECT_REASONS = (
    "wrong_target",
    "wrong_step",
    "after_end",
    "bad_frame",
    "unsupported_mask",
    "non_finite",
    "out_of_range",
    "internal_error",
)

RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = 0, 2, 3, 4
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6
OBSERVER_INTERVAL_S = 0.1  # telemetry period of peers that only observe (10 Hz)
# SYS_STATUS sensor bits: gyro, accel, mag, baro, GPS, attitude, local position (XY), AHRS
_SENSORS = 1 | 2 | 4 | 8 | 32 | 2048 | 16384 | 0x200000
_PREARM = 0x10000000
_GEOFENCE = 0x100000  # health 1, present/enabled 0: MAVProxy sees no fence breach (PX4-NOTES 5)
# AUTOPILOT_VERSION capabilities: PX4's 59647 without FTP (32), plus SET_POSITION_TARGET_GLOBAL_INT (256)
CAPABILITIES = (59647 & ~32) | 256
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # 1.15.0 official (QGC wants >= 1.4.1)
MSG_SET_POSITION_TARGET_GLOBAL_INT = 86
_SETPOINT_IDS = (
    codec.MSG_SET_POSITION_TARGET_LOCAL_NED,
    codec.MSG_SET_ATTITUDE_TARGET,
    MSG_SET_POSITION_TARGET_GLOBAL_INT,
)


@dataclass(frozen=True)
class VehicleParams:
    """What one vehicle needs to know: global ``vehicle_id`` (system id = id + 1), the
    autopilot's airframe mass ``m_u`` kg, ``g`` m/s^2, ``max_thrust`` N, control step ``dt`` s,
    ``home`` (lat deg, lon deg, alt m) of the local origin, ``epoch_us`` of simulated t = 0
    (SYSTEM_TIME), ``lockstep`` clock or not; ``alpha`` the plant's order (autopilot);
    ``boot_mode`` (None: OFFBOARD in lockstep, HOLD otherwise); ``offboard_timeout`` s (PX4
    COM_OF_LOSS_T); ``ground_z`` m or None; ``autopilot`` and ``controller`` specs (gains);
    ``kinematic``: a leader whose state is its trajectory (always armed in OFFBOARD; commands
    that would fly it are DENIED)."""

    vehicle_id: int
    m_u: float
    g: float
    max_thrust: float
    dt: float
    home: tuple[float, float, float]
    epoch_us: int
    lockstep: bool
    alpha: float = 0.9
    boot_mode: Mode | None = None
    offboard_timeout: float = 0.5
    ground_z: float | None = None
    autopilot: AutopilotSpec = field(default_factory=AutopilotSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    kinematic: bool = False

    @property
    def system_id(self) -> int:
        return self.vehicle_id + 1


class VehicleEndpoint:
    """The MAVLink state machine of one vehicle (see the module docstring). ``plant`` gives the
    plant parameters of this vehicle (None: none exposed)."""

    def __init__(self, params: VehicleParams, endpoint: MavlinkEndpoint, plant: PlantAccess | None = None):
        self.p = params
        self.ep = endpoint
        self.decoder = SetpointDecoder(params.m_u, params.g, params.max_thrust)
        self.hover = np.array([0.0, 0.0, params.m_u * params.g])
        aps = params.autopilot
        spec = ControllerSpec(
            **{
                **{f: getattr(params.controller, f) for f in ("lambda1", "lambda2", "rho", "k1", "k2", "gamma_m")},
                **{f: getattr(params.controller, f) for f in ("m_hat0", "m_min", "m_max")},
            },
            switching=aps.switching,
            phi=aps.phi,
        )
        limits = AutopilotLimits(aps.xy_speed, aps.up_speed, aps.down_speed)
        autopilot = Autopilot(spec, alpha=params.alpha, g=params.g, dt=params.dt, limits=limits)
        if not params.kinematic:
            autopilot.prepare()  # its tables now, not in the middle of a real-time step
        boot = params.boot_mode or (Mode.OFFBOARD if params.lockstep else Mode.HOLD)
        fcfg = FlightConfig(params.dt, params.lockstep, boot, params.offboard_timeout, params.ground_z)
        self.flight = Flight(fcfg, aps, autopilot, self.status, self.send_heartbeat)
        self.mission = MissionServer(self)
        self.flight.mission = self.mission.runner
        if params.kinematic:
            self.flight.armed = True
        self.plant = plant
        self.params: ParamTable = vehicle_parameters(self, plant)
        self.battery = tm.Battery(params.dt)
        self.pending = None  # lockstep: the setpoint for the current step (force array or TrackingSetpoint)
        self.latest = None  # realtime: the newest valid setpoint
        self.latest_k = 0  # realtime: step at which `latest` arrived (or control started)
        self.k = 0
        self.snapshot: tm.VehicleSnapshot | None = None
        self.periods = {mid: self._period(s) for mid, s in tm.DEFAULT_INTERVALS_S.items()}
        #: steps between the telemetry datagrams of peers that only observe (10 Hz)
        self.observer_period = self._period(OBSERVER_INTERVAL_S)
        # periodic streams (and the observers' datagrams) of vehicle i fall due at k = -i mod
        # period (timebase.staggered): one emulator's vehicles do not all pack their 1 Hz and 10 Hz
        # messages in the same step; vehicle 0 keeps k = 0, period, ...
        self._phase = -params.vehicle_id
        self.setpoints_accepted = 0
        self.setpoints_replaced = 0
        self.failsafe_entries = 0
        self.failsafe_steps = 0
        self.commands: Counter[str] = Counter()
        self.command_results: Counter[str] = Counter()
        self.ignored: Counter[str] = Counter()
        self.statustexts = 0
        self.param_events: list[tuple[int, str, float]] = []
        self.on_param_set: Callable[[str, float], None] | None = None
        #: who sent what (sitl/peers.py), for the run's interference check
        self.ledger = PeerLedger()
        self._last_heartbeat_wall = -1e9
        self._last_expiry_wall = -1e9
        self._reported_total = 0
        self._last_report_wall = -1e9
        self._param_queue: list[tuple[int, tuple]] = []  # (index, destination) still to send

    # ----------------------------------------------------------------- state

    @property
    def armed(self) -> bool:
        return self.flight.armed

    @property
    def failsafe(self) -> bool:
        return self.flight.failsafe

    @property
    def holds_barrier(self) -> bool:
        """Armed in OFFBOARD and not in failsafe: the lockstep waits for this vehicle's setpoint."""
        return self.flight.holds_barrier

    def _period(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.p.dt)))

    def time_boot_ms(self, k: int) -> int:
        return time_boot_ms(k, self.p.dt)

    def _targets_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.p.system_id) and target_component in (0, 1)

    # ----------------------------------------------------------------- receiving

    def handle(self, messages: list[Received], k: int, finished: bool = False) -> None:
        """Act on received messages while the vehicle sits at step ``k``."""
        self.k = k
        for r in messages:
            mid = r.msg_id
            try:
                kind = message_kind(r.name, r.msg)
                self.ledger.note(r.addr, r.sysid, r.compid, kind)
                if is_control(kind):
                    self.ep.promote(r.addr)  # full-rate telemetry only to peers that act on us
                if mid in _SETPOINT_IDS:
                    self._setpoint(r, k, finished)
                elif mid == codec.MSG_COMMAND_LONG or mid == codec.MSG_COMMAND_INT:
                    self._command(r)
                elif mid == 11:  # SET_MODE -> DO_SET_MODE, ACKed as 176 (PX4)
                    self._set_mode_message(r)
                elif mid in (20, 21, 23):
                    self._param(r)
                elif mid == 111:
                    self._timesync(r)
                elif mid == 4:
                    self._ping(r)
                elif mid == 110:
                    self._ftp(r)
                elif self.mission.handles(mid):
                    self.mission.handle(r)
                else:
                    self.ignored[r.name] += 1
            except Exception as exc:  # a bug or a message shape we did not foresee: never fatal
                report_internal(f"vehicle {self.p.vehicle_id} handling {r.name}", exc)
                self.ep.reject("internal_error")
                self.status(SEV_WARNING, f"internal error on {r.name}: {type(exc).__name__}"[:50])

    def _setpoint(self, r: Received, k: int, finished: bool) -> None:
        m = r.msg
        if not self._targets_us(m.target_system, m.target_component):
            self.ep.reject("wrong_target")
            return
        if r.msg_id == codec.MSG_SET_POSITION_TARGET_LOCAL_NED and self.decoder.is_direct(m):
            u, reason = self.decoder.position_target(m)
        elif r.msg_id == codec.MSG_SET_ATTITUDE_TARGET:
            u, reason = self.decoder.attitude_target(m)
        else:
            u, reason = self.decoder.tracking(
                m, self.p.home if r.msg_id == MSG_SET_POSITION_TARGET_GLOBAL_INT else None
            )
        if reason is not None:
            self.ep.reject(reason)
            return
        if finished:
            self.ep.reject("after_end")
            return
        tracking = u if isinstance(u, TrackingSetpoint) else None
        if self.p.lockstep and self.flight.mode is Mode.OFFBOARD and self.armed:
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
        self.flight.setpoint_received(k, tracking)

    def _command(self, r: Received) -> None:
        m = r.msg
        if not self._targets_us(m.target_system, m.target_component):
            self.ep.reject("wrong_target")
            return
        cmd = int(m.command)
        self.commands[COMMAND_NAMES.get(cmd, f"unsupported_{cmd}")] += 1
        res = execute(self, r)
        self.command_results[f"{cmd}:{res.result}"] += 1
        self.ep.send(self.ep.mav.command_ack_encode(cmd, res.result, 0, res.reason, r.sysid, r.compid), to=r.addr)
        for mid in res.replies:
            msg = self.build(mid)
            if msg is not None:
                self.ep.send(msg, to=r.addr)
        for msg in res.extra:
            self.ep.send(msg, to=r.addr)

    def _set_mode_message(self, r: Received) -> None:
        m = r.msg
        if m.target_system not in (0, self.p.system_id):
            self.ep.reject("wrong_target")
            return
        main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
        mode = mode_from_set_mode(int(m.base_mode), float(main), float(sub))
        ok = mode is not None and self.flight.set_mode(mode)[0]
        self.commands["set_mode"] += 1
        self.ep.send(self.ep.mav.command_ack_encode(176, 0 if ok else 1, 0, 0, r.sysid, r.compid), to=r.addr)

    def set_interval(self, p: list[float], p7: float) -> int:
        """SET_MESSAGE_INTERVAL (PX4: FAILED for HEARTBEAT, unknown streams, or p3/p4/p7 set)."""
        msg_id, interval_us = p[0], p[1]
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            self.ep.reject("non_finite")
            return RESULT_FAILED
        extra = [v for v in (p[2], p[3], p7) if not (math.isnan(v) or v == 0)]
        mid = int(msg_id)
        if extra or mid not in tm.DEFAULT_INTERVALS_S or mid == tm.MSG_HEARTBEAT:
            return RESULT_FAILED
        if interval_us < 0:
            self.periods[mid] = 0  # disabled
        elif interval_us == 0:
            self.periods[mid] = self._period(tm.DEFAULT_INTERVALS_S[mid])
        else:
            self.periods[mid] = self._period(interval_us * 1e-6)
        return RESULT_ACCEPTED

    def interval_message(self, mid: int):
        """MESSAGE_INTERVAL for stream ``mid`` (-1 = off or unknown)."""
        period = self.periods.get(mid, 0)
        us = int(round(period * self.p.dt * 1e6)) if period else -1
        return self.ep.mav.message_interval_encode(mid, us)

    def _param(self, r: Received) -> None:
        m = r.msg
        if not self._targets_us(m.target_system, m.target_component):
            self.ep.reject("wrong_target")
            return
        table = self.params
        if r.msg_id == 21:  # PARAM_REQUEST_LIST: queued, sent 20 a datagram
            self._param_queue = [(i, r.addr) for i in range(len(table))]
            self.commands["param_request_list"] += 1
            self.flush_params()
            return
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if r.msg_id == 20:
            i = table.lookup(name, int(m.param_index))
            if i is None:
                self.status(SEV_WARNING, f"param not found: {name or m.param_index}")
                return
            self.ep.send(self.ep.mav.param_value_encode(*table.value_fields(i)), to=r.addr)
            return
        i, refusal = table.set(name, float(m.param_value), int(m.param_type))
        if refusal is not None:
            reason, why = refusal
            self.ep.reject(reason)
            self.status(SEV_WARNING, f"param refused: {why}"[:50])
        else:
            value = table[name]
            self.param_events.append((self.k, name, value))
            if self.on_param_set is not None:
                self.on_param_set(name, value)
        if i is not None:
            self.ep.send(self.ep.mav.param_value_encode(*table.value_fields(i)))  # every link hears a change

    def flush_params(self) -> None:
        """Send up to 20 queued PARAM_VALUEs (one datagram per destination); the rest next time."""
        if not self._param_queue:
            return
        batch, self._param_queue = self._param_queue[:20], self._param_queue[20:]
        by_dest: dict = {}
        for i, addr in batch:
            by_dest.setdefault(addr, []).append(
                self.ep.pack(self.ep.mav.param_value_encode(*self.params.value_fields(i)))
            )
        for addr, frames in by_dest.items():
            self.ep.send_frames(frames, to=addr)

    def _timesync(self, r: Received) -> None:
        m = r.msg
        if m.tc1 == 0:  # a request: our boot time in ns (simulated), their ts1 echoed
            self.ep.send(self.ep.mav.timesync_encode(int(round(self.k * self.p.dt * 1e9)), m.ts1), to=r.addr)

    def _ftp(self, r: Received) -> None:
        """MAVFTP is not served: every request gets a NAK ``FileNotFound`` at once (as PX4 answers
        ``@PARAM/param.pck``), so MAVProxy falls back to PARAM_REQUEST_LIST without its 3 s wait."""
        m = r.msg
        if m.target_system not in (0, self.p.system_id) or m.target_component not in (0, 1):
            self.ep.reject("wrong_target")
            return
        req = bytes(m.payload)
        seq = (int.from_bytes(req[0:2], "little") + 1) & 0xFFFF
        nak = bytearray(251)
        nak[0:2] = seq.to_bytes(2, "little")
        nak[2] = req[2]  # session
        nak[3] = 129  # NAK
        nak[4] = 1  # size: one error byte
        nak[5] = req[3]  # the request's opcode
        nak[12] = 10  # FileNotFound
        self.commands["ftp_nak"] += 1
        self.ep.send(self.ep.mav.file_transfer_protocol_encode(0, r.sysid, r.compid, list(nak)), to=r.addr)

    def _ping(self, r: Received) -> None:
        m = r.msg
        if m.target_system == 0 and m.target_component == 0:
            self.ep.send(self.ep.mav.ping_encode(m.time_usec, m.seq, r.sysid, r.compid), to=r.addr)

    # ----------------------------------------------------------------- control

    def command_force(self) -> np.ndarray:
        """The force (3,) N NEU to apply over the current step (see :meth:`.flight.Flight.force`)."""
        s = self.snapshot
        u = self.pending if self.p.lockstep and self.flight.mode is Mode.OFFBOARD else self.latest
        direct = None
        if isinstance(u, TrackingSetpoint):
            self.flight.offboard = u
        elif u is not None:
            direct = u
        if self.flight.failsafe and self.armed:
            self.failsafe_steps += 1
        if s is None:
            return np.zeros(3)
        return self.flight.force(s.x, s.v, direct)

    def enter_failsafe(self, why: str) -> None:
        """Offboard setpoints lost: HOLD at the current position (autopilot), STATUSTEXT, HEARTBEAT."""
        if self.flight.failsafe or not self.armed:
            return
        self.failsafe_entries += 1
        self.latest = None
        self.pending = None
        self.flight.enter_failsafe(why)

    def begin_step(self, snapshot: tm.VehicleSnapshot) -> None:
        """Enter step ``snapshot.k``: flight bookkeeping, forget the old setpoint (lockstep), send
        the due telemetry."""
        self.k = snapshot.k
        self.snapshot = snapshot
        self.pending = None
        self.flight.observe(snapshot.k, snapshot.x, snapshot.contact)
        self.battery.step(self.armed, snapshot.u_applied)
        self.mission.tick()
        self.send_telemetry(full=False)

    # ----------------------------------------------------------------- sending

    def status(self, severity: int, text: str) -> None:
        """STATUSTEXT to every destination."""
        self.statustexts += 1
        self.ep.send(self.ep.mav.statustext_encode(severity, text.encode()[:50]))

    def _heartbeat_msg(self):
        fl = self.flight
        return self.ep.mav.heartbeat_encode(
            *heartbeat_fields(fl.mode, fl.armed, fl.prearm_failure() is None, fl.failsafe)
        )

    def send_heartbeat(self) -> None:
        self._last_heartbeat_wall = time.monotonic()
        self.ep.send(self._heartbeat_msg())

    def send_telemetry(self, full: bool) -> None:
        """Send the streams due at the current step (``full``: every enabled stream, as when
        re-sending while the lockstep waits), all frames of the step in one datagram: to the
        configured destinations and the peers that act on the vehicle every step, to peers that
        only observe every :attr:`observer_period` steps (one spoofed HEARTBEAT from each of
        thousands of addresses cannot multiply the vehicle's work)."""
        k = self.snapshot.k
        ep = self.ep
        frames = []
        for mid, period in self.periods.items():
            if period and (full or staggered(k, self._phase, period)):
                if mid == tm.MSG_HEARTBEAT:
                    self._last_heartbeat_wall = time.monotonic()
                if mid in codec.HOT_MESSAGES:
                    frames.append(ep.pack_hot(mid, self._hot_values(mid)))
                else:
                    frames.append(ep.pack(self.build(mid)))
        ep.send_frames(frames, everyone=full or staggered(k, self._phase, self.observer_period))

    def _hot_values(self, mid: int) -> tuple:
        s = self.snapshot
        ms = s.time_boot_ms
        if mid == codec.MSG_LOCAL_POSITION_NED:  # NEU -> NED: z -> -z (exact, as wire.neu_to_ned)
            x0, x1, x2 = s.x.tolist()
            v0, v1, v2 = s.velocity.tolist()
            return (ms, x0, x1, -x2, v0, v1, -v2)
        if mid == codec.MSG_DEBUG_VECT:  # the a-order velocity D^a x, NED (controllers read it)
            v0, v1, v2 = s.v.tolist()
            return (tm.V_ALPHA_NAME, ms * 1000, v0, v1, -v2)
        if mid == codec.MSG_ATTITUDE:
            roll, pitch = tm.attitude_from_force(s.u_applied if s.k > 0 else self.hover)
            return (ms, roll, pitch, 0.0, 0.0, 0.0, 0.0)
        if mid == codec.MSG_NAMED_VALUE_FLOAT:
            return (ms, b"m_true", s.m_true)
        return (self.p.epoch_us + int(round(s.k * self.p.dt * 1e6)), ms)  # SYSTEM_TIME

    def can_build(self, mid: int) -> bool:
        """Whether REQUEST_MESSAGE ``mid`` has something to send."""
        return mid in tm.DEFAULT_INTERVALS_S or mid == tm.MSG_AUTOPILOT_VERSION

    def build(self, mid: int):
        """The pymavlink message ``mid`` describing the vehicle now, or None if unsupported."""
        s, mav, fl = self.snapshot, self.ep.mav, self.flight
        if mid in codec.HOT_MESSAGES and mid in tm.DEFAULT_INTERVALS_S:
            return mavlink2.mavlink_map[mid](*self._hot_values(mid))
        if mid == tm.MSG_HEARTBEAT:
            return self._heartbeat_msg()
        if mid == tm.MSG_SYS_STATUS:
            errors = min(sum(self.ep.rejected.values()), 65535)
            prearm = _PREARM if fl.prearm_failure() is None else 0
            b = self.battery
            return mav.sys_status_encode(
                _SENSORS | prearm,
                _SENSORS | prearm,
                _SENSORS | prearm | _GEOFENCE,
                0,
                b.voltage_field,
                b.current_field,
                b.remaining_field,
                0,
                errors,
                0,
                0,
                0,
                0,
            )
        if mid == tm.MSG_GLOBAL_POSITION_INT:
            lat, lon, alt, rel, vx, vy, vz = tm.global_position(s.x, s.velocity, self.p.home)
            return mav.global_position_int_encode(s.time_boot_ms, lat, lon, alt, rel, vx, vy, vz, 65535)
        if mid == tm.MSG_GPS_RAW_INT:
            lat, lon, alt, _rel, vx, vy, _vz = tm.global_position(s.x, s.velocity, self.p.home)
            vel = int(min(65534, math.hypot(vx, vy)))
            cog = int(round(math.degrees(math.atan2(vy, vx)) % 360 * 100)) if vel else 65535
            return mav.gps_raw_int_encode(s.time_boot_ms * 1000, 3, lat, lon, alt, 70, 110, vel, cog, 10)
        if mid == tm.MSG_EXTENDED_SYS_STATE:
            return mav.extended_sys_state_encode(0, fl.landed_state())
        if mid == tm.MSG_HOME_POSITION:
            h = fl.home if fl.home is not None else s.x
            lat, lon, alt, *_ = tm.global_position(h, np.zeros(3), self.p.home)
            return mav.home_position_encode(
                lat, lon, alt, float(h[0]), float(h[1]), -float(h[2]), [1, 0, 0, 0], 0, 0, 0, s.time_boot_ms * 1000
            )
        if mid == tm.MSG_BATTERY_STATUS:
            b = self.battery
            volts = [b.voltage_field] + [65535] * 9
            return mav.battery_status_encode(
                0,
                0,
                1,
                32767,
                volts,
                b.current_field,
                b.consumed_field,
                -1,
                b.remaining_field,
            )
        if mid == tm.MSG_MISSION_CURRENT:
            return self.mission.current_message()
        if mid == tm.MSG_AUTOPILOT_VERSION:
            zeros8 = [0] * 8
            return mav.autopilot_version_encode(
                CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, zeros8, zeros8, zeros8, 0, 0, self.p.system_id
            )
        return None

    def housekeeping(self, now: float) -> None:
        """Wall-clock duties: HEARTBEAT at least once a second, drop silent peers, report
        counters, send queued parameters."""
        if now - self._last_heartbeat_wall >= 1.0 and self.snapshot is not None:
            self.send_heartbeat()
        if now - self._last_expiry_wall >= 1.0:
            self._last_expiry_wall = now
            self.ep.expire_peers(now)
            self.ep.save_signing_state()  # a restart must not reopen the replay window
        self.flush_params()
        self.mission.housekeeping(now)
        total = sum(self.ep.rejected.values())
        if total != self._reported_total and now - self._last_report_wall >= 1.0:
            self._reported_total = total
            self._last_report_wall = now
            ms = self.time_boot_ms(self.k)
            self.ep.send(self.ep.mav.named_value_int_encode(ms, b"rejected", min(total, 2**31 - 1)))
            parts = ", ".join(f"{r} {n}" for r, n in self.ep.rejected.most_common())
            self.status(SEV_WARNING, f"rejected {total}: {parts}"[:50])
