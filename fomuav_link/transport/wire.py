"""The MAVLink wire as numbers: frames, float32 rounding and setpoint kinds.

This is the one place where NEU (the core's frame, z up) meets NED (MAVLink's
MAV_FRAME_LOCAL_NED, z down) and where float64 meets the wire's float32. The
vehicle side (``sitl``), the controller side (``controllers``) and the
in-process simulator's ``--wire mavlink`` option all call these functions, so
the rounding happens at the same places with the same arithmetic.

Setpoint kinds (how a commanded force ``u_c`` travels to a vehicle):

- ``force``: SET_POSITION_TARGET_LOCAL_NED with POSITION_TARGET_TYPEMASK_FORCE_SET,
  ``afx, afy, afz`` the force in newtons, NED (our extension: PX4/ArduPilot refuse it).
- ``acceleration``: the same message without the force bit; the controller sends
  ``a = u_c / m_u - g e3`` and the vehicle's autopilot, which knows only its
  airframe mass ``m_u``, applies ``m_u (a + g e3)``.
- ``attitude``: SET_ATTITUDE_TARGET, the quaternion that turns the body thrust
  axis onto ``u_c`` and the normalised thrust ``|u_c| / max_thrust`` clipped to
  [0, 1]; the vehicle applies ``thrust * max_thrust`` along that axis.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, ProtocolError
from ..kinds import SETPOINT_KINDS

__all__ = [
    "SETPOINT_KINDS",
    "f32",
    "neu_to_ned",
    "ned_to_neu",
    "telemetry_roundtrip",
    "force_to_acceleration",
    "acceleration_to_force",
    "force_to_attitude",
    "attitude_to_force",
    "setpoint_roundtrip",
    "MAV_FRAME_LOCAL_NED",
    "TYPEMASK_FORCE_SET",
    "TYPEMASK_ACCEL_IGNORE",
    "TYPE_MASK_ACCELERATION",
    "TYPE_MASK_FORCE",
    "ATTITUDE_TYPEMASK_BODY_RATES_IGNORE",
    "ATTITUDE_TYPEMASK_THROTTLE_ATTITUDE_IGNORE",
    "MAV_FRAME_BODY_NED",
    "MAV_FRAMES_GLOBAL_INT",
    "TYPEMASK_POS_AXES",
    "TYPEMASK_VEL_AXES",
    "TYPEMASK_ACC_AXES",
]

# MAVLink's numbers for the setpoint kinds (common.xml; tests/sitl/test_codec.py checks them against
# pymavlink's dialect, which this module does not import to keep the simulator's start-up light).
MAV_FRAME_LOCAL_NED = 1
TYPEMASK_FORCE_SET = 512  # POSITION_TARGET_TYPEMASK_FORCE_SET: afx..afz are a force (our extension)
TYPEMASK_ACCEL_IGNORE = 64 | 128 | 256  # POSITION_TARGET_TYPEMASK_A{X,Y,Z}_IGNORE
# what the controllers send: ignore position (1|2|4), velocity (8|16|32), yaw (1024), yaw rate (2048)
TYPE_MASK_ACCELERATION = 1 | 2 | 4 | 8 | 16 | 32 | 1024 | 2048
TYPE_MASK_FORCE = TYPE_MASK_ACCELERATION | TYPEMASK_FORCE_SET
ATTITUDE_TYPEMASK_BODY_RATES_IGNORE = 1 | 2 | 4  # ATTITUDE_TARGET_TYPEMASK_BODY_{ROLL,PITCH,YAW}_RATE_IGNORE
ATTITUDE_TYPEMASK_THROTTLE_ATTITUDE_IGNORE = 64 | 128  # ATTITUDE_TARGET_TYPEMASK_{THROTTLE,ATTITUDE}_IGNORE
# what the vehicles' autopilot reads: the "ignore" bit of each axis, and the frames it flies
MAV_FRAME_BODY_NED = 8
MAV_FRAMES_GLOBAL_INT = (5, 6, 11)  # GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT, GLOBAL_TERRAIN_ALT_INT
TYPEMASK_POS_AXES = (1, 2, 4)  # POSITION_TARGET_TYPEMASK_{X,Y,Z}_IGNORE
TYPEMASK_VEL_AXES = (8, 16, 32)  # POSITION_TARGET_TYPEMASK_V{X,Y,Z}_IGNORE
TYPEMASK_ACC_AXES = (64, 128, 256)  # POSITION_TARGET_TYPEMASK_A{X,Y,Z}_IGNORE

_FLIP = np.array([1.0, 1.0, -1.0])


def f32(a) -> np.ndarray:
    """``a`` rounded to float32 as MAVLink carries it, returned as float64."""
    return np.asarray(a, dtype=np.float64).astype(np.float32).astype(np.float64)


def neu_to_ned(a) -> np.ndarray:
    """(..., 3) NEU vectors to NED: ``(x, y, z) -> (x, y, -z)`` (exact in floating point)."""
    return np.asarray(a, dtype=np.float64) * _FLIP


ned_to_neu = neu_to_ned  # the map is its own inverse


def telemetry_roundtrip(x, v) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and a-order velocity (m/s^a), (..., 3) NEU, as a controller reads them from
    LOCAL_POSITION_NED (float32 fields)."""
    return f32(x), f32(v)


def force_to_acceleration(u_c, m_u: float, g: float) -> np.ndarray:
    """Acceleration setpoint (m/s^2, NEU) an autopilot of airframe mass ``m_u`` turns back into ``u_c``."""
    a = np.asarray(u_c, dtype=np.float64) / m_u
    a[..., 2] -= g
    return a


def acceleration_to_force(a, m_u: float, g: float) -> np.ndarray:
    """Force (N, NEU) an autopilot of airframe mass ``m_u`` applies for acceleration setpoint ``a``
    (m/s^2, NEU): ``m_u (a + g e3)``."""
    f = np.array(a, dtype=np.float64)
    f[..., 2] += g
    return m_u * f


def force_to_attitude(u_c, max_thrust: float) -> tuple[np.ndarray, float]:
    """Quaternion ``(w, x, y, z)`` (body FRD to local NED, yaw 0) and normalised thrust in [0, 1]
    for one force ``u_c`` (3,) N NEU. Zero force gives the identity and zero thrust."""
    f_ned = neu_to_ned(u_c)
    norm = float(np.sqrt(f_ned[0] ** 2 + f_ned[1] ** 2 + f_ned[2] ** 2))
    if norm == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0]), 0.0
    d = f_ned / norm
    # Shortest rotation taking the body thrust axis -z_b = (0, 0, -1) onto d.
    b = np.array([0.0, 0.0, -1.0])
    cross = np.cross(b, d)
    w = 1.0 + float(np.dot(b, d))
    if w < 1e-12:  # thrust straight down: rotate pi about body x
        q = np.array([0.0, 1.0, 0.0, 0.0])
    else:
        q = np.array([w, cross[0], cross[1], cross[2]])
        q /= np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    return q, float(min(max(norm / max_thrust, 0.0), 1.0))


def attitude_to_force(q, thrust: float, max_thrust: float) -> np.ndarray:
    """Force (3,) N NEU for quaternion ``q`` (w, x, y, z; body FRD to NED) and normalised thrust
    (clipped to [0, 1]) times ``max_thrust``, along the body's -z axis."""
    w, x, y, z = (float(c) for c in q)
    n = np.sqrt(w * w + x * x + y * y + z * z)
    if not np.isfinite(n) or n == 0.0:
        raise ProtocolError("quaternion must be finite and non-zero")
    w, x, y, z = w / n, x / n, y / n, z / n
    # third column of R(q) is the body z axis in NED; thrust acts along -z_b
    zb = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    t = min(max(float(thrust), 0.0), 1.0) * max_thrust
    return ned_to_neu(-t * zb)


def setpoint_roundtrip(u_c, kind: str, m_u, g: float, max_thrust) -> np.ndarray:
    """The force (..., 3) N NEU a vehicle applies when a controller sends ``u_c`` as a ``kind``
    setpoint over MAVLink (float32 fields). ``m_u`` and ``max_thrust`` are scalars or (n,) per vehicle."""
    u = np.asarray(u_c, dtype=np.float64)
    if kind == "force":
        return ned_to_neu(f32(neu_to_ned(u)))
    if kind == "acceleration":
        m = np.asarray(m_u, dtype=np.float64)[..., None] if np.ndim(m_u) else m_u
        a = f32(neu_to_ned(u / m - np.array([0.0, 0.0, g])))
        return m * (ned_to_neu(a) + np.array([0.0, 0.0, g]))
    if kind == "attitude":
        flat = u.reshape(-1, 3)
        tmax = np.broadcast_to(np.asarray(max_thrust, dtype=np.float64), (flat.shape[0],))
        out = np.empty_like(flat)
        for i in range(flat.shape[0]):
            q, thrust = force_to_attitude(flat[i], float(tmax[i]))
            out[i] = attitude_to_force(f32(q), float(f32(thrust)), float(tmax[i]))
        return out.reshape(u.shape)
    raise ConfigError(f"controller.setpoint: must be one of {SETPOINT_KINDS}, got {kind!r}")
