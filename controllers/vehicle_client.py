"""A controller's MAVLink link to its vehicle: handshake, arming, lockstep telemetry, setpoints.

Built on :class:`fomuav_link.transport.mavlink_endpoint.MavlinkEndpoint` (one UDP socket, the
fast codec for the hot messages, signing when the scenario has a key). The controller is a
MAVLink peer of its vehicle (system id ``uav + 1``, component 1) with its own identity: the
vehicle's system id and component 191 (MAV_COMP_ID_ONBOARD_COMPUTER, a companion computer),
and it sends a HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER) once a second of simulated time, in the
datagram of that step's setpoint.

Velocity: LOCAL_POSITION_NED ``vx..vz`` is the physical dx/dt; the a-order velocity ``D^a x``
the containment law needs comes in DEBUG_VECT ``v_alpha`` (NED, float32), sent just before
LOCAL_POSITION_NED in the same datagram with ``time_usec = time_boot_ms * 1000``.

Lockstep (docs/ARCHITECTURE.md): the vehicle at step ``k`` sends LOCAL_POSITION_NED with
``time_boot_ms = round(k dt 1000)``; :meth:`VehicleClient.wait_state` blocks (``select``, never
busy-waiting) until that message is in and returns position and velocity in NEU, float64
holding the float32 wire values exactly. :meth:`VehicleClient.send_setpoint` sends the step's
setpoint, stamped with the same ``time_boot_ms``, and in the same UDP datagram the step's
controller signals (DEBUG_VECT ``s``, ``e``, ``ev``, ``nn``, ``u_c`` and NAMED_VALUE_FLOAT
``m_hat``; every :data:`SIGNALS_EVERY`-th step by default, staggered by UAV id:
:func:`~fomuav_link.timebase.staggered`), so they land in the vehicle's .tlog at no extra
wake-up. Both are hot messages of the fast codec (byte-identical to pymavlink, tested).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fomuav_link.errors import ConfigError, ProtocolError, TransportError
from fomuav_link.timebase import staggered, step_of_time_boot_ms, time_boot_ms
from fomuav_link.transport import mavlink_codec as codec
from fomuav_link.transport import wire
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.px4_modes import CUSTOM_MODE_FAILSAFE

__all__ = [
    "SIGNALS_EVERY",
    "CONTROLLER_SYSID",
    "CONTROLLER_COMPID",
    "encode_debug_vect",
    "encode_named_value_float",
    "VehicleAccess",
    "VehicleClient",
    "LinkStats",
]

#: Default decimation of the controller signals sent to the vehicle's .tlog (DEBUG_VECT s, e, ev,
#: nn, u_c and NAMED_VALUE_FLOAT m_hat, in the setpoint's datagram): every 10th step. Every step
#: of every signal is in ``controller_<i>.npz``; the tlog copy is for MAVLink tools, and at every
#: step its 6 extra frames a vehicle were the emulator's largest per-step cost (parse, CRC, log
#: 60 frames a step for 10 vehicles). ``--signals-every 1`` restores every step.
SIGNALS_EVERY = 10

CONTROLLER_SYSID = 255  # a ground-station id (tools that talk to a vehicle without a controller)
CONTROLLER_COMPID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED = 0
MSG_STATUSTEXT = 253
MSG_HEARTBEAT = 0
MAV_MODE_FLAG_SAFETY_ARMED = 128
#: what a controller reads while stepping: its telemetry, the vehicle's notices (failsafe) and
#: HEARTBEATs (armed, mode: a disarm or mode change it did not ask for is interference)
_STEPPING_READS = frozenset((codec.MSG_LOCAL_POSITION_NED, codec.MSG_DEBUG_VECT, MSG_STATUSTEXT, MSG_HEARTBEAT))
_MAX_UNEXPECTED = 20
V_ALPHA = "v_alpha"


def encode_debug_vect(seq: int, sysid: int, compid: int, name: bytes, time_usec: int, x, y, z) -> bytes:
    """DEBUG_VECT frame (``name`` up to 10 bytes; x, y, z rounded to float32)."""
    return codec.encode_debug_vect(seq, sysid, compid, name, time_usec, x, y, z)


def encode_named_value_float(seq: int, sysid: int, compid: int, name: bytes, time_boot_ms: int, value) -> bytes:
    """NAMED_VALUE_FLOAT frame (``name`` up to 10 bytes, ``value`` rounded to float32)."""
    return codec.encode_named_value_float(seq, sysid, compid, time_boot_ms, name, value)


@dataclass
class LinkStats:
    """Counters of one controller's link: telemetry messages read, stale ones skipped (another
    step's stamp), failsafe notices (STATUSTEXT) seen, setpoints sent, wall time blocked on
    telemetry (s)."""

    telemetry: int = 0
    stale: int = 0
    skipped_steps: int = 0
    failsafe_notices: int = 0
    setpoints: int = 0
    wait_s: float = 0.0
    #: the UDP port this controller sends from (how the run tells its controller from other peers)
    local_port: int = 0
    #: what the vehicle's HEARTBEATs showed that this controller did not ask for (disarm, mode change)
    unexpected: list = field(default_factory=list)


class VehicleAccess(Protocol):
    """What a follower controller needs of its vehicle (:class:`VehicleClient` over MAVLink; an
    in-process vehicle in the tests): connect, arm, read the state of step ``k``, send step ``k``."""

    stats: LinkStats

    def open(self) -> VehicleAccess: ...

    def close(self) -> None: ...

    def connect(self, timeout: float) -> None:
        """Until the vehicle answers (raises TransportError after ``timeout`` s)."""

    def arm(self, timeout: float) -> None:
        """Arm the vehicle (raises ProtocolError if refused, TransportError on timeout)."""

    def wait_state(self, k: int, timeout: float, newest: bool = False) -> tuple[int, np.ndarray, np.ndarray]:
        """``(k_read, x (3,) m, v (3,) m/s^a)`` NEU, as read from the wire (float32-rounded)."""

    def send_step(
        self,
        k: int,
        u_c: np.ndarray,
        signals: dict[str, np.ndarray] | None = None,
        scalars: dict[str, float] | None = None,
    ) -> None:
        """The force ``u_c`` (3,) N NEU for step ``k`` (and the step's signals for the log)."""


class VehicleClient:
    """The MAVLink side of one controller process (no I/O before :meth:`open`).

    Args:
        uav: the vehicle's global id (system id ``uav + 1``).
        address: (host, port) of the vehicle's endpoint.
        dt: control step, s (stamps are ``round(k dt 1000)`` ms).
        setpoint: ``force``, ``acceleration`` or ``attitude`` (scenario.controller.setpoint).
        m_u: airframe mass known to the vehicle's autopilot, kg (acceleration setpoints).
        g: gravity, m/s^2.
        max_thrust: the vehicle's thrust at normalised thrust 1, N (attitude setpoints).
        signing_key: 32-byte MAVLink 2 signing key or None.
    """

    def __init__(
        self,
        uav: int,
        address: tuple[str, int],
        dt: float,
        setpoint: str,
        m_u: float,
        g: float,
        max_thrust: float,
        signing_key: bytes | None = None,
    ):
        if setpoint not in wire.SETPOINT_KINDS:
            raise ConfigError(f"controller.setpoint: must be one of {wire.SETPOINT_KINDS}, got {setpoint!r}")
        self.uav = int(uav)
        self.target = self.uav + 1
        self.address = (address[0], int(address[1]))
        self.dt = float(dt)
        self.kind = setpoint
        self.m_u, self.g, self.max_thrust = float(m_u), float(g), float(max_thrust)
        # bind the wildcard address: the vehicle may be on another host (or network namespace)
        self.ep = MavlinkEndpoint(
            self.target, CONTROLLER_COMPID, bind=("0.0.0.0", 0), remotes=[self.address], signing_key=signing_key
        )
        self.heartbeat_every = max(1, int(round(1.0 / self.dt)))
        self._v_alpha: dict[int, tuple[float, float, float]] = {}
        self.stats = LinkStats()
        self.statustext: list[str] = []
        self.armed = False  # this controller armed the vehicle (arm() returned)
        self.k = 0  # the step being waited for (for the notes)
        self._mode: int | None = None  # custom_mode of the first HEARTBEAT after arming
        self._disarmed: str | None = None

    # ------------------------------------------------------------------ life cycle

    def open(self) -> VehicleClient:
        self.ep.open()
        self.stats.local_port = self.ep.address[1]
        return self

    def close(self) -> None:
        self.ep.close()

    def __enter__(self) -> VehicleClient:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _heartbeat_msg(self):
        # MAV_TYPE_ONBOARD_CONTROLLER (18), MAV_AUTOPILOT_INVALID (8), MAV_STATE_ACTIVE
        return self.ep.mav.heartbeat_encode(18, 8, 0, 0, 4)

    def _heartbeat(self) -> None:
        self.ep.send(self._heartbeat_msg())

    def heartbeat_frame(self, k: int) -> bytes:
        """A HEARTBEAT frame when step ``k`` is a whole second of simulated time, else b""."""
        return self.ep.pack(self._heartbeat_msg()) if staggered(k, self.uav, self.heartbeat_every) else b""

    def _note(self, r) -> None:
        if r.name == "STATUSTEXT":
            text = r.msg.text if isinstance(r.msg.text, str) else r.msg.text.decode(errors="replace")
            self.statustext.append(text)
            if "failsafe" in text.lower():
                self.stats.failsafe_notices += 1
        elif r.name == "HEARTBEAT" and self.armed and r.sysid == self.target and r.compid == 1:
            self._watch(r.msg)

    def _unexpected(self, what: str) -> None:
        if len(self.stats.unexpected) < _MAX_UNEXPECTED:
            self.stats.unexpected.append(what)

    def _watch(self, hb) -> None:
        """A HEARTBEAT of our armed vehicle: a disarm or a mode change we did not ask for is noted
        (a disarm ends this controller's run: :meth:`wait_state` raises ProtocolError)."""
        if not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED and self._disarmed is None:
            self._disarmed = f"vehicle {self.uav} disarmed at step {self.k}, not by its controller (HEARTBEAT)"
            self._unexpected(self._disarmed)
        mode = int(hb.custom_mode)
        if self._mode is None:
            self._mode = mode
        elif mode != self._mode and mode != CUSTOM_MODE_FAILSAFE:
            self._unexpected(f"vehicle {self.uav} mode changed to custom_mode {mode} at step {self.k} (HEARTBEAT)")
            self._mode = mode

    def connect(self, timeout: float) -> None:
        """Send HEARTBEATs until the vehicle's HEARTBEAT comes back (the vehicle now knows us)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._heartbeat()
            if self.ep.wait(0.2):
                for r in self.ep.receive():
                    self._note(r)
                    if r.name == "HEARTBEAT" and r.sysid == self.target:
                        return
        raise TransportError(
            f"vehicle {self.uav} at udp {self.address[0]}:{self.address[1]}: no HEARTBEAT within {timeout:.0f} s"
        )

    def arm(self, timeout: float) -> None:
        """COMMAND_LONG arm, repeated every 0.5 s until COMMAND_ACK (accepted) comes back."""
        deadline = time.monotonic() + timeout
        msg = self.ep.mav.command_long_encode(self.target, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        while time.monotonic() < deadline:
            self.ep.send(msg)
            until = time.monotonic() + 0.5
            while time.monotonic() < until:
                if not self.ep.wait(max(0.0, until - time.monotonic())):
                    break
                for r in self.ep.receive():
                    self._note(r)
                    if r.name == "COMMAND_ACK" and r.msg.command == MAV_CMD_COMPONENT_ARM_DISARM:
                        if r.msg.result != MAV_RESULT_ACCEPTED:
                            raise ProtocolError(f"vehicle {self.uav} refused to arm (MAV_RESULT {r.msg.result})")
                        self.armed = True
                        return
        raise TransportError(f"vehicle {self.uav}: no COMMAND_ACK to arming within {timeout:.0f} s")

    # ------------------------------------------------------------------ lockstep

    def wait_state(self, k: int, timeout: float, newest: bool = False) -> tuple[int, np.ndarray, np.ndarray]:
        """``(k_read, x (3,), v (3,))`` NEU from the LOCAL_POSITION_NED of step ``k``.

        Only LOCAL_POSITION_NED, DEBUG_VECT (``v_alpha``: the a-order velocity returned as ``v``)
        and STATUSTEXT are decoded (the step's other frames are passed over).
        Lockstep (``newest=False``): exactly step ``k``; other stamps are counted as stale.
        Real time (``newest=True``): the newest telemetry stamped ``>= k`` (skipped steps counted).
        Raises TransportError after ``timeout`` s without it.
        """
        want = time_boot_ms(k, self.dt)
        self.k = k
        t0 = time.monotonic()
        deadline = t0 + timeout
        found = None
        while True:
            if self._disarmed is not None:
                raise ProtocolError(self._disarmed)
            for r in self.ep.receive(only=_STEPPING_READS):  # ATTITUDE, m_true, ...: not decoded
                if r.msg_id == codec.MSG_DEBUG_VECT and r.sysid == self.target:
                    name = r.msg.name if isinstance(r.msg.name, str) else r.msg.name.decode(errors="replace")
                    if name.rstrip("\x00") == V_ALPHA:
                        m = r.msg
                        self._v_alpha[int(m.time_usec // 1000)] = (m.x, m.y, m.z)
                    continue
                if r.msg_id == codec.MSG_LOCAL_POSITION_NED and r.sysid == self.target:
                    m = r.msg
                    self.stats.telemetry += 1
                    if m.time_boot_ms == want or (newest and m.time_boot_ms > want):
                        if found is None or m.time_boot_ms > found.time_boot_ms:
                            found = m
                    elif m.time_boot_ms > want:
                        if self._disarmed is not None:
                            raise ProtocolError(self._disarmed)
                        # lockstep broken: the vehicle stepped without our setpoint (its failsafe)
                        raise TransportError(
                            f"vehicle {self.uav} moved on to {m.time_boot_ms} ms while this controller is at step {k} "
                            f"({want} ms): it stepped without our setpoint (failsafe after its setpoint timeout?)"
                        )
                    else:
                        self.stats.stale += 1
                else:
                    self._note(r)
            if found is not None and found.time_boot_ms in self._v_alpha:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                what = "DEBUG_VECT v_alpha" if found is not None else "telemetry"
                raise TransportError(f"vehicle {self.uav}: no {what} of step {k} ({want} ms) within {timeout:.0f} s")
            self.ep.wait(min(left, 1.0))
        self.stats.wait_s += time.monotonic() - t0
        k_read = k
        if found.time_boot_ms != want:
            k_read = step_of_time_boot_ms(found.time_boot_ms, self.dt)
            self.stats.skipped_steps += k_read - k
        va = self._v_alpha.pop(found.time_boot_ms)
        for stamp in [s for s in self._v_alpha if s < found.time_boot_ms]:
            del self._v_alpha[stamp]
        x = np.array((found.x, found.y, -found.z))
        v = np.array((va[0], va[1], -va[2]))
        return k_read, x, v

    def setpoint_frames(self, k: int, u_c: np.ndarray) -> bytes:
        """The frame carrying force ``u_c`` (3,) N NEU for step ``k`` as this link's setpoint kind."""
        ms = time_boot_ms(k, self.dt)
        ep = self.ep
        if self.kind == "attitude":
            q, thrust = wire.force_to_attitude(u_c, self.max_thrust)
            msg = ep.mav.set_attitude_target_encode(
                ms,
                self.target,
                1,
                wire.ATTITUDE_TYPEMASK_BODY_RATES_IGNORE,
                [float(c) for c in q],
                0.0,
                0.0,
                0.0,
                thrust,
            )
            return ep.pack(msg)
        if self.kind == "force":
            a, mask = u_c, wire.TYPE_MASK_FORCE
        else:
            a, mask = wire.force_to_acceleration(u_c, self.m_u, self.g), wire.TYPE_MASK_ACCELERATION
        values = (
            ms,
            self.target,
            1,
            wire.MAV_FRAME_LOCAL_NED,
            mask,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            float(a[0]),
            float(a[1]),
            -float(a[2]),
            0.0,
            0.0,
        )
        return ep.pack_hot(codec.MSG_SET_POSITION_TARGET_LOCAL_NED, values)

    def signal_frames(self, k: int, signals: dict[str, np.ndarray], scalars: dict[str, float]) -> bytes:
        """DEBUG_VECT frames of the (3,) ``signals`` and NAMED_VALUE_FLOAT of the ``scalars``, stamped
        with step ``k`` (the fast codec, signed when the link has a key)."""
        ms = time_boot_ms(k, self.dt)
        usec = ms * 1000
        pack = self.ep.pack_hot
        out = [
            pack(codec.MSG_DEBUG_VECT, (name.encode(), usec, float(vec[0]), float(vec[1]), float(vec[2])))
            for name, vec in signals.items()
        ]
        out += [pack(codec.MSG_NAMED_VALUE_FLOAT, (ms, name.encode(), float(val))) for name, val in scalars.items()]
        return b"".join(out)

    def send(self, frames: bytes) -> None:
        """Send already packed frames to the vehicle in one datagram."""
        self.ep.send_raw(frames)
        self.stats.setpoints += 1

    def send_step(
        self,
        k: int,
        u_c: np.ndarray,
        signals: dict[str, np.ndarray] | None = None,
        scalars: dict[str, float] | None = None,
    ) -> None:
        """The setpoint of step ``k``, the controller's HEARTBEAT on whole seconds and, if given,
        the step's signals, in one datagram."""
        frames = self.setpoint_frames(k, u_c) + self.heartbeat_frame(k)
        if signals is not None:
            frames += self.signal_frames(k, signals, scalars or {})
        self.send(frames)
