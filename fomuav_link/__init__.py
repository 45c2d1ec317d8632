"""fomuav-link: fractional-order adaptive sliding-mode containment of UAV swarms.

The core library: numerics, models, controllers, scenarios, metrics, reports
and the in-process reference simulator. It knows nothing of processes; the
``sitl``, ``controllers`` and ``fmu`` packages import it, never the reverse.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (
    BadFMUError,
    ConfigError,
    FMUError,
    FMUVariableError,
    FomuavError,
    NumericalError,
    OutputError,
    ProcessLost,
    ProtocolError,
    ScenarioError,
    StepTimeout,
    TopologyError,
    TransportError,
    UsageError,
)

__all__ = [
    "__version__",
    "FomuavError",
    "ConfigError",
    "ScenarioError",
    "TopologyError",
    "NumericalError",
    "TransportError",
    "ProtocolError",
    "FMUError",
    "BadFMUError",
    "FMUVariableError",
    "ProcessLost",
    "UsageError",
    "StepTimeout",
    "OutputError",
]
