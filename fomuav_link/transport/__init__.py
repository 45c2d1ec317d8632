"""Transports: the MAVLink wire (frames, float32 rounding, setpoint kinds), the state bus
(in-memory and zenoh), the MAVLink codec, endpoint and .tlog writer.

Only the wire helpers are re-exported here; the bus, zenoh, codec and tlog modules are imported
by name (``fomuav_link.transport.zenoh_bus`` ...) so that importing the core never loads zenoh.
"""

from .wire import (
    SETPOINT_KINDS,
    acceleration_to_force,
    attitude_to_force,
    f32,
    force_to_acceleration,
    force_to_attitude,
    ned_to_neu,
    neu_to_ned,
    setpoint_roundtrip,
    telemetry_roundtrip,
)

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
]
