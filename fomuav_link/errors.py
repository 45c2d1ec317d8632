"""The exception tree of fomuav-link, in one place.

Every error the project raises on purpose derives from :class:`FomuavError`
and from the standard exception that best describes it, so callers can catch
either::

    FomuavError
    ├── ConfigError(ValueError)          bad user input: arguments, shapes, values (exit 2)
    │   └── ScenarioError                a scenario file that is missing, unknown
    │                                    or ill-typed at a named field path
    ├── TopologyError(ValueError)        a graph that breaks Assumption 4.1 (exit 2)
    ├── UsageError(RuntimeError)         a call out of order or on a component in the wrong
    │                                    state: a bug in the caller, not bad input
    ├── NumericalError(ArithmeticError)  NaN/Inf in a state, a diverged run
    ├── TransportError(ConnectionError)  MAVLink or zenoh link problems
    │   └── ProtocolError                malformed or refused messages
    ├── StepTimeout(TimeoutError)        a step waited longer than its timeout for a peer
    ├── FMUError(RuntimeError)           an FMU that cannot be built, loaded or driven
    │   └── BadFMUError(ConfigError)     an FMU that is bad input: not an FMU, wrong kind or
    │       │                            version, no binary for this platform, refused by --strict
    │       └── FMUVariableError(KeyError)  missing or wrongly typed FMU variables
    ├── ProcessLost(RuntimeError)        a co-simulation process died or went silent
    └── OutputError(OSError)             a run's output cannot be written (full disk,
                                         read-only file system); names the path

Outside this tree the code raises only what the language asks for (``NotImplementedError`` in
abstract methods) and the schema layer's ``TypeError`` for a schema that is itself wrong
(``tests/core/test_errors.py`` checks). The command line maps ConfigError and TopologyError to
exit 2, OutputError to 74 (EX_IOERR, the processes of a run; ``fomuav run`` itself ends with
status ``io_error`` and exit 1), every other FomuavError to exit 1. An exception that is caught to keep a process alive
(a callback, a message handler) goes through :func:`report_internal`: counted by the caller and
written with its traceback to the process's log, never swallowed.
"""

from __future__ import annotations

import sys
import traceback
from typing import TextIO

__all__ = [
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
    "report_internal",
    "OutputError",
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


class UsageError(FomuavError, RuntimeError):
    """A call out of order (a step before reset, steps not consecutive, a query beyond what a
    history holds): a bug in the calling code, not bad user input."""


class StepTimeout(FomuavError, TimeoutError):
    """A step waited longer than its (wall-clock) timeout for a peer's data."""


class NumericalError(FomuavError, ArithmeticError):
    """A non-finite value in a state or input, or a run that diverged."""


class TransportError(FomuavError, ConnectionError):
    """A MAVLink or zenoh link that cannot be opened or went away."""


class ProtocolError(TransportError):
    """A malformed, unsigned, misaddressed or otherwise refused message."""


class FMUError(FomuavError, RuntimeError):
    """An FMU that cannot be built, loaded, instantiated or stepped."""


class BadFMUError(FMUError, ConfigError):
    """An FMU given by the user that cannot serve: not a zip, no or an unreadable
    modelDescription.xml, not FMI 2.0/3.0 co-simulation, no binary for this platform, lacking a
    required port, or refused by ``--strict``. Bad input (exit 2), also an :class:`FMUError`."""


class FMUVariableError(BadFMUError, KeyError):
    """An FMU lacks a required variable, or has it with the wrong type."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want prose
        return str(self.args[0]) if self.args else ""


class ProcessLost(FomuavError, RuntimeError):
    """A co-simulation process died or stopped answering."""


class OutputError(FomuavError, OSError):
    """A run's output cannot be written: ``path`` and the operating system's ``errno`` /
    ``strerror`` (ENOSPC, EROFS, EDQUOT, ...), or a preflight that finds it would not fit."""

    def __init__(self, path, cause: OSError | str):
        if isinstance(cause, OSError):
            super().__init__(cause.errno, cause.strerror or str(cause))
        else:
            super().__init__(None, cause)
        self.path = str(path)

    def __str__(self) -> str:
        code = f"[Errno {self.errno}] " if self.errno is not None else ""
        return f"cannot write {self.path}: {code}{self.strerror}"


def report_internal(where: str, exc: BaseException, stream: TextIO | None = None) -> None:
    """Write an exception caught to keep a process alive, with its traceback, to ``stream``
    (default stderr, i.e. the process's log): ``where`` says what was being done."""
    out = stream if stream is not None else sys.stderr
    out.write(f"internal error in {where}: {type(exc).__name__}: {exc}\n")
    out.write("".join(traceback.format_exception(exc)))
    out.flush()
