"""The vehicle's parameters and the MAVLink parameter protocol (PX4-NOTES section 6).

PARAM_REQUEST_LIST sends every parameter (PARAM_VALUE with ``param_count`` and ``param_index``,
in the table's order, 20 to a datagram); PARAM_REQUEST_READ by name (index -1) or by index;
PARAM_SET stores the value and echoes one PARAM_VALUE with the stored value, bit for bit.
Types are INT32 (6) and REAL32 (9) only; INT32 travels **bytewise** in the float field, as PX4
(MAVSDK and MAVProxy decode it so for autopilot 12). A PARAM_SET that is refused -- unknown name,
wrong type, read-only, out of the parameter's bounds, or a plant parameter the plant cannot
change live -- is counted by reason, answered with a STATUSTEXT and a PARAM_VALUE carrying the
old value (so every client sees its set failed), and changes nothing.

Plant parameters (``FOM_*``) are read from and written to the running plant
(:meth:`fomuav_link.model.plant.FractionalPlant.set_parameter`): a change takes effect at the
next plant step (in lockstep: the step from the step the vehicle sits at when the PARAM_SET is
handled), and is recorded (the emulator's ``param_events``, the tlog has the messages).
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from fomuav_link.errors import ConfigError

__all__ = ["Param", "ParamTable", "INT32", "REAL32", "float_bits", "int_from_float_bits", "REFUSE_REASONS"]

INT32, REAL32 = 6, 9
REFUSE_REASONS = ("param_unknown", "param_type", "param_read_only", "param_bounds", "param_not_live")
_F = struct.Struct("<f")
_I = struct.Struct("<i")


def float_bits(value: int) -> float:
    """An int32 carried bytewise in MAVLink's float field (PX4's encoding)."""
    return _F.unpack(_I.pack(int(value)))[0]


def int_from_float_bits(value: float) -> int:
    """The int32 whose bytes are the float32 ``value`` (inverse of :func:`float_bits`)."""
    return _I.unpack(_F.pack(value))[0]


def _f32(value: float) -> float:
    return _F.unpack(_F.pack(value))[0]


@dataclass
class Param:
    """One parameter: ``name`` (<= 16 chars), ``kind`` INT32 or REAL32, current ``value``,
    inclusive bounds ``lo``..``hi``, ``read_only``; ``getter``/``setter`` for values that live
    elsewhere (the plant, the flight settings). A setter raises ConfigError to refuse."""

    name: str
    kind: int
    value: float
    lo: float = -math.inf
    hi: float = math.inf
    read_only: bool = False
    getter: Callable[[], float] | None = None
    setter: Callable[[float], None] | None = None
    doc: str = ""

    def current(self) -> float:
        return float(self.getter()) if self.getter is not None else self.value


class ParamTable:
    """Ordered parameters with the protocol's encoding (see the module docstring)."""

    def __init__(self, params: list[Param]):
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise ConfigError("params: duplicate parameter names")
        for p in params:
            if len(p.name) > 16:
                raise ConfigError(f"params: name longer than 16 characters: {p.name}")
        self.params = list(params)
        self.index = {p.name: i for i, p in enumerate(self.params)}
        self.refused: Counter[str] = Counter()
        self.changes = 0

    def __len__(self) -> int:
        return len(self.params)

    def __getitem__(self, name: str) -> float:
        return self.params[self.index[name]].current()

    def wire_value(self, p: Param) -> float:
        """The float field of PARAM_VALUE for ``p`` (INT32 bytewise)."""
        v = p.current()
        return float_bits(int(v)) if p.kind == INT32 else _f32(v)

    def value_fields(self, i: int) -> tuple[bytes, float, int, int, int]:
        """PARAM_VALUE fields (param_id, param_value, param_type, param_count, param_index)."""
        p = self.params[i]
        return p.name.encode(), self.wire_value(p), p.kind, len(self.params), i

    def lookup(self, name: str, index: int) -> int | None:
        """Index of a PARAM_REQUEST_READ (by name when ``index`` is -1)."""
        if index >= 0:
            return index if index < len(self.params) else None
        return self.index.get(name)

    def set(self, name: str, wire_value: float, kind: int) -> tuple[int | None, tuple[str, str] | None]:
        """Handle a PARAM_SET: ``(index, None)`` when stored, ``(index or None, (reason, text))``
        when refused (reason one of :data:`REFUSE_REASONS`)."""
        i = self.index.get(name)
        if i is None:
            return self._refuse(None, "param_unknown", f"unknown parameter {name}")
        p = self.params[i]
        if kind != p.kind:
            return self._refuse(i, "param_type", f"{name}: type {kind}, expected {p.kind}")
        if p.read_only:
            return self._refuse(i, "param_read_only", f"{name} is read-only")
        value = float(int_from_float_bits(wire_value)) if kind == INT32 else float(wire_value)
        if not (math.isfinite(value) and p.lo <= value <= p.hi):
            return self._refuse(i, "param_bounds", f"{name}={value:g} outside [{p.lo:g}, {p.hi:g}]")
        if p.setter is not None:
            try:
                p.setter(value)
            except ConfigError as exc:
                return self._refuse(i, "param_not_live", f"{name}: {exc}")
        if p.getter is None:
            p.value = value
        self.changes += 1
        return i, None

    def _refuse(self, i: int | None, reason: str, text: str) -> tuple[int | None, tuple[str, str]]:
        self.refused[reason] += 1
        return i, (reason, text)
