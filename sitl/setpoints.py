"""Offboard setpoints -> the commanded force ``u_c`` (3,) N NEU a vehicle applies.

Two messages are accepted (SPEC section 5):

- SET_POSITION_TARGET_LOCAL_NED, ``coordinate_frame`` MAV_FRAME_LOCAL_NED (1), the acceleration
  bits of ``type_mask`` clear (position, velocity, yaw and yaw rate are ignored whatever the
  mask says). ``afx, afy, afz`` is a force in N (NED) when POSITION_TARGET_TYPEMASK_FORCE_SET
  (512) is set -- our extension, PX4/ArduPilot refuse it -- and otherwise an acceleration in
  m/s^2 (NED) that the autopilot turns into ``m_u (a + g e3)`` with its airframe mass ``m_u``
  (:func:`fomuav_link.transport.wire.acceleration_to_force`; the payload is unknown to it).
- SET_ATTITUDE_TARGET: quaternion ``q`` (w, x, y, z; body FRD to NED) and the scalar normalised
  ``thrust`` in [0, 1] times the vehicle's ``max_thrust``
  (:func:`fomuav_link.transport.wire.attitude_to_force`); body rates ignored; the attitude and
  throttle "ignore" bits must be clear.

The wire carries float32; the float64 values used here are exactly those float32 values, so the
result equals :func:`fomuav_link.transport.wire.setpoint_roundtrip` of what the sender meant.

Position, velocity and acceleration setpoints (any PX4-valid ``type_mask`` without the FORCE
bit, frames LOCAL_NED and BODY_NED -- yaw is always 0 here, so BODY_NED velocity is LOCAL_NED's
and its position is ignored, as PX4 -- and SET_POSITION_TARGET_GLOBAL_INT in the GLOBAL_INT,
GLOBAL_RELATIVE_ALT_INT and GLOBAL_TERRAIN_ALT_INT frames) are decoded by
:meth:`SetpointDecoder.tracking` into a
:class:`~fomuav_link.control.autopilot.TrackingSetpoint` the onboard autopilot flies; an
acceleration-only setpoint keeps the direct path above (bit-identical for the controllers). A
NaN in a used field means "unused" (MAVLink); a mask that uses nothing but yaw is
``unsupported_mask``; positions beyond 1e6 m or velocities/accelerations beyond 100 are
``out_of_range``.

Refusals are returned as a reason string (counted by the vehicle): ``bad_frame``,
``unsupported_mask``, ``non_finite`` (NaN/Inf in a used field), ``out_of_range`` (``|u_c| >``
:data:`MAX_FORCE_N`, thrust outside [0, 1], quaternion norm outside [0.5, 2]).
"""

from __future__ import annotations

import math

import numpy as np

from fomuav_link.control.autopilot import TrackingSetpoint
from fomuav_link.transport import wire

from .telemetry import local_from_global

__all__ = [
    "MAX_FORCE_N",
    "FORCE_SET",
    "ACCEL_IGNORE_MASK",
    "ATTITUDE_IGNORE_MASK",
    "SetpointDecoder",
]

#: Largest commanded force accepted, N (2 orders of magnitude above any quadrotor's thrust).
MAX_FORCE_N = 1e4
FORCE_SET = wire.TYPEMASK_FORCE_SET
ACCEL_IGNORE_MASK = wire.TYPEMASK_ACCEL_IGNORE
ATTITUDE_IGNORE_MASK = wire.ATTITUDE_TYPEMASK_THROTTLE_ATTITUDE_IGNORE
MAV_FRAME_LOCAL_NED = wire.MAV_FRAME_LOCAL_NED
MAV_FRAME_BODY_NED = wire.MAV_FRAME_BODY_NED
GLOBAL_FRAMES = wire.MAV_FRAMES_GLOBAL_INT
_POS, _VEL, _ACC = wire.TYPEMASK_POS_AXES, wire.TYPEMASK_VEL_AXES, wire.TYPEMASK_ACC_AXES
_POS_VEL_IGNORE = sum(_POS) + sum(_VEL)


class SetpointDecoder:
    """Turns setpoint messages of one vehicle into forces.

    Args:
        m_u: airframe mass known to the autopilot, kg.
        g: gravity, m/s^2.
        max_thrust: thrust at normalised thrust 1, N.
    """

    def __init__(self, m_u: float, g: float, max_thrust: float):
        self.m_u = float(m_u)
        self.g = float(g)
        self.max_thrust = float(max_thrust)

    def is_direct(self, msg) -> bool:
        """Whether a SET_POSITION_TARGET_LOCAL_NED goes straight to the plant: a force (FORCE
        bit), or an acceleration with position and velocity unused."""
        mask = msg.type_mask
        return bool(mask & FORCE_SET) or (mask & _POS_VEL_IGNORE == _POS_VEL_IGNORE and not mask & ACCEL_IGNORE_MASK)

    def tracking(self, msg, home: tuple[float, float, float] | None = None):
        """``(TrackingSetpoint NEU, None)`` or ``(None, reason)`` for a position / velocity /
        acceleration setpoint (SET_POSITION_TARGET_LOCAL_NED, or _GLOBAL_INT with ``home``)."""
        mask = int(msg.type_mask)
        frame = msg.coordinate_frame
        if home is None:
            if frame not in (MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_NED):
                return None, "bad_frame"
            pos_ned = [float(msg.x), float(msg.y), float(msg.z)]
        else:
            if frame not in GLOBAL_FRAMES:
                return None, "bad_frame"
            lat, lon, alt = msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt)
            if frame == 5:  # AMSL
                alt -= home[2]
            n, e = local_from_global(lat, lon, home)
            pos_ned = [n, e, -alt]
        body = frame == MAV_FRAME_BODY_NED
        vals = {
            "pos": [math.nan if (mask & b or body) else c for b, c in zip(_POS, pos_ned)],
            "vel": [math.nan if mask & b else float(c) for b, c in zip(_VEL, (msg.vx, msg.vy, msg.vz))],
            "acc": [math.nan if mask & b else float(c) for b, c in zip(_ACC, (msg.afx, msg.afy, msg.afz))],
        }
        if all(mask & b for b in (*_POS, *_VEL, *_ACC)):
            return None, "unsupported_mask"  # yaw / yaw rate alone: PX4 calls it invalid
        used = [c for v in vals.values() for c in v if not math.isnan(c)]
        if not used or any(math.isinf(c) for c in used):
            return None, "non_finite"
        limits = {"pos": 1e6, "vel": 100.0, "acc": 100.0}
        for key, vec in vals.items():
            if any(abs(c) > limits[key] for c in vec if not math.isnan(c)):
                return None, "out_of_range"
        flip = np.array([1.0, 1.0, -1.0])
        sp = TrackingSetpoint(np.array(vals["pos"]) * flip, np.array(vals["vel"]) * flip, np.array(vals["acc"]) * flip)
        return sp, None

    def position_target(self, msg) -> tuple[np.ndarray | None, str | None]:
        """``(u_c, None)`` or ``(None, reason)`` for a direct SET_POSITION_TARGET_LOCAL_NED."""
        if msg.coordinate_frame != MAV_FRAME_LOCAL_NED:
            return None, "bad_frame"
        if msg.type_mask & ACCEL_IGNORE_MASK:
            return None, "unsupported_mask"
        a = (msg.afx, msg.afy, msg.afz)
        if not all(math.isfinite(c) for c in a):
            return None, "non_finite"
        if msg.type_mask & FORCE_SET:  # the hot path: NED -> NEU is z -> -z, exact
            fx, fy, fz = float(a[0]), float(a[1]), -float(a[2])
            if math.sqrt(fx * fx + fy * fy + fz * fz) > MAX_FORCE_N:
                return None, "out_of_range"
            return np.array((fx, fy, fz)), None
        vec = wire.ned_to_neu(np.array(a, dtype=np.float64))
        if msg.type_mask & FORCE_SET:
            u = vec
        else:
            u = wire.acceleration_to_force(vec, self.m_u, self.g)
        if not _bounded(u):
            return None, "out_of_range"
        return u, None

    def attitude_target(self, msg) -> tuple[np.ndarray | None, str | None]:
        """``(u_c, None)`` or ``(None, reason)`` for a SET_ATTITUDE_TARGET."""
        if msg.type_mask & ATTITUDE_IGNORE_MASK:
            return None, "unsupported_mask"
        q = tuple(float(c) for c in msg.q)
        thrust = float(msg.thrust)
        if not (all(math.isfinite(c) for c in q) and math.isfinite(thrust)):
            return None, "non_finite"
        qn = math.sqrt(sum(c * c for c in q))
        if not (0.5 <= qn <= 2.0) or not (0.0 <= thrust <= 1.0):
            return None, "out_of_range"
        u = wire.attitude_to_force(q, thrust, self.max_thrust)
        if not _bounded(u):
            return None, "out_of_range"
        return u, None


def _bounded(u: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(u))) and float(np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])) <= MAX_FORCE_N
