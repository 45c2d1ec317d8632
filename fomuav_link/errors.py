"""The exception tree of fomuav-link, in one place.

Every error the project raises on purpose derives from :class:`FomuavError`
and from the standard exception that best describes it, so callers can catch
either::

    FomuavError
    ├── ConfigError(ValueError)          bad user input: arguments, shapes, values
    │   └── ScenarioError                a scenario file that is missing, unknown
    │                                    or ill-typed at a named field path
    ├── TopologyError(ValueError)        a graph that breaks Assumption 4.1
    ├── NumericalError(ArithmeticError)  NaN/Inf in a state, a diverged run
    ├── TransportError(ConnectionError)  MAVLink or zenoh link problems
    │   └── ProtocolError                malformed or refused messages
    ├── FMUError(RuntimeError)           an FMU that cannot be built, loaded or driven
    │   └── FMUVariableError(KeyError)   missing or wrongly typed FMU variables
    └── ProcessLost(RuntimeError)        a co-simulation process died or went silent
"""

from __future__ import annotations

__all__ = [
    "FomuavError",
    "ConfigError",
    "ScenarioError",
    "TopologyError",
    "NumericalError",
    "TransportError",
    "ProtocolError",
    "FMUError",
    "FMUVariableError",
    "ProcessLost",
]


class FomuavError(Exception):
    """Base of every error raised on purpose by fomuav-link."""


class ConfigError(FomuavError, ValueError):
    """Bad user input: an argument, an array shape or a value out of range."""


class ScenarioError(ConfigError):
    """A scenario that cannot be loaded; ``path`` names the offending field.

    ``path`` is a dotted field path such as ``"vehicle.payload.steps[1].mass"``.
    """

    def __init__(self, path: str, message: str):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)


class TopologyError(FomuavError, ValueError):
    """A communication graph that violates Assumption 4.1 (or is malformed)."""


class NumericalError(FomuavError, ArithmeticError):
    """A non-finite value in a state or input, or a run that diverged."""


class TransportError(FomuavError, ConnectionError):
    """A MAVLink or zenoh link that cannot be opened or went away."""


class ProtocolError(TransportError):
    """A malformed, unsigned, misaddressed or otherwise refused message."""


class FMUError(FomuavError, RuntimeError):
    """An FMU that cannot be built, loaded, instantiated or stepped."""


class FMUVariableError(FMUError, KeyError):
    """An FMU lacks a required variable, or has it with the wrong type."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want prose
        return str(self.args[0]) if self.args else ""


class ProcessLost(FomuavError, RuntimeError):
    """A co-simulation process died or stopped answering."""
