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

Refusals are returned as a reason string (counted by the vehicle): ``bad_frame``,
``unsupported_mask``, ``non_finite`` (NaN/Inf in a used field), ``out_of_range`` (``|u_c| >``
:data:`MAX_FORCE_N`, thrust outside [0, 1], quaternion norm outside [0.5, 2]).
"""

from __future__ import annotations

import math

import numpy as np

from fomuav_link.transport import wire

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

    def position_target(self, msg) -> tuple[np.ndarray | None, str | None]:
        """``(u_c, None)`` or ``(None, reason)`` for a SET_POSITION_TARGET_LOCAL_NED."""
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
