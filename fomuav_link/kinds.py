"""Every closed list of names the project accepts, written once.

The scenario schema (:mod:`fomuav_link.scenario`) annotates its fields with these ``Literal``
types (so a scenario file is validated against them); the command lines offer the same tuples as
``choices``; the components check against them. A new kind is added here and nowhere else.
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = [
    "ControllerKind",
    "SwitchingKind",
    "SetpointKind",
    "ClockKind",
    "MemoryKind",
    "ZenohTopology",
    "ProcessLossPolicy",
    "VehicleProcesses",
    "WireKind",
    "PortsKind",
    "StartKind",
    "CONTROLLER_KINDS",
    "SWITCHING_KINDS",
    "SETPOINT_KINDS",
    "CLOCK_KINDS",
    "MEMORY_KINDS",
    "ZENOH_TOPOLOGIES",
    "PROCESS_LOSS_POLICIES",
    "VEHICLE_PROCESSES",
    "WIRE_KINDS",
    "PORTS_KINDS",
    "START_KINDS",
]

ControllerKind = Literal["ftag", "published", "baseline"]
SwitchingKind = Literal["sign", "boundary"]
SetpointKind = Literal["force", "acceleration", "attitude"]
ClockKind = Literal["lockstep", "realtime"]
MemoryKind = Literal["soe", "full"]
ZenohTopology = Literal["mesh", "router"]
ProcessLossPolicy = Literal["abort", "continue"]
VehicleProcesses = Literal["one", "per-uav"]
WireKind = Literal["none", "mavlink"]  # the simulator's float32 rounding of the MAVLink wire
PortsKind = Literal["px4", "bind"]  # a vehicle's UDP ports: PX4 SITL's (sends first) or it listens
StartKind = Literal["auto", "boot", "armed"]  # when a vehicle process's simulated time starts

CONTROLLER_KINDS: tuple[str, ...] = get_args(ControllerKind)
SWITCHING_KINDS: tuple[str, ...] = get_args(SwitchingKind)
SETPOINT_KINDS: tuple[str, ...] = get_args(SetpointKind)
CLOCK_KINDS: tuple[str, ...] = get_args(ClockKind)
MEMORY_KINDS: tuple[str, ...] = get_args(MemoryKind)
ZENOH_TOPOLOGIES: tuple[str, ...] = get_args(ZenohTopology)
PROCESS_LOSS_POLICIES: tuple[str, ...] = get_args(ProcessLossPolicy)
VEHICLE_PROCESSES: tuple[str, ...] = get_args(VehicleProcesses)
WIRE_KINDS: tuple[str, ...] = get_args(WireKind)
PORTS_KINDS: tuple[str, ...] = get_args(PortsKind)
START_KINDS: tuple[str, ...] = get_args(StartKind)
