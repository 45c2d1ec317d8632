"""The communication network: topology (Laplacians, containment target, Assumption 4.1), distance
to the leaders' convex hull, delayed neighbour histories and containment errors."""

from __future__ import annotations

from .errors import (
    ContainmentErrors,
    SlotTable,
    build_slot_table,
    containment_errors,
    slot_containment_errors,
    slot_states,
)
from .history import DelayedHistory, HistoryRing, interpolate, query_time
from .hull import hull_dimension, hull_distance
from .series import NetworkSeries, network_series
from .topology import Link, Topology

__all__ = [
    "Link",
    "Topology",
    "hull_distance",
    "hull_dimension",
    "interpolate",
    "query_time",
    "DelayedHistory",
    "HistoryRing",
    "ContainmentErrors",
    "containment_errors",
    "SlotTable",
    "build_slot_table",
    "slot_containment_errors",
    "slot_states",
    "NetworkSeries",
    "network_series",
]
