"""SITL vehicles that speak MAVLink 2: the plant emulator process (``fomuav sitl``).

See ``sitl/README.md`` for ports, messages, modes and counters, and docs/ARCHITECTURE.md
("Lockstep protocol") for the clock.
"""

from .emulator import Emulator, EmulatorConfig, EmulatorResult, ExitStatus
from .setpoints import MAX_FORCE_N, SetpointDecoder
from .telemetry import CUSTOM_MODE_FAILSAFE, CUSTOM_MODE_OFFBOARD
from .vehicle import VEHICLE_REJECT_REASONS, VehicleEndpoint, VehicleParams

__all__ = [
    "Emulator",
    "EmulatorConfig",
    "EmulatorResult",
    "ExitStatus",
    "MAX_FORCE_N",
    "SetpointDecoder",
    "CUSTOM_MODE_OFFBOARD",
    "CUSTOM_MODE_FAILSAFE",
    "VEHICLE_REJECT_REASONS",
    "VehicleEndpoint",
    "VehicleParams",
]
