"""Transports: the MAVLink wire (frames, rounding), the state bus (in-memory and zenoh)."""
