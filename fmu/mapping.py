"""Port mappings: which variable of a plant FMU serves each of our variable names, and how.

Our names are those of ``fmu/variables.py`` (``u_c_x``, ``x``, ``vx``,
``m_true``, ``alpha``, ``payload_t_1`` ...). Names are matched in this order
(docs/fmu-swap.md): the contract name itself, then a mapping entry. A mapping
sends some of our names to the names another FMU uses; unmapped names are
looked up as they are. Mapping a name to ``""`` says "this FMU does not have
it": allowed for every name except the required ports (``fmu/contract.py``).

An entry is either a name or a table ``{ name = "...", scale = S }``: the FMU's
value times ``S`` is ours, for every causality::

    ours = scale * theirs          (outputs: read;  inputs and parameters: theirs = ours / scale)

so an FMU in NED maps ``z = { name = "pos_down", scale = -1.0 }`` and an FMU
taking kN maps ``u_c_x = { name = "F_n", scale = 1000.0 }``. Integer and
Boolean variables take no scale. Without a ``scale`` the units the FMU
declares decide (``fmu/contract.py``, e.g. ``kN`` -> 1000); where it declares
none, 1.

Where a mapping comes from, first found wins: ``--fmu-map FILE`` (or the
``mapping=`` argument), the scenario's ``[plant.fmu.map]`` table, the sidecar
``<stem>.map.toml`` beside the FMU. File form: a TOML file whose ``[map]``
table (or, without one, whose top level) holds the entries::

    [map]
    u_c_x = "F_north"
    z = { name = "pos_down", scale = -1.0 }
    alpha = ""          # the FMU has no order parameter

``fomuav fmu map-template PATH`` prints a starter file for any FMU.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from fomuav_link.errors import ConfigError

from .variables import VARIABLES, VARIANTS, Variant

__all__ = [
    "REQUIRED",
    "OPTIONAL_OUTPUTS",
    "Target",
    "load_mapping",
    "resolve_mapping",
    "variant_mapping",
    "render_mapping",
    "entry_toml",
]

OUR_NAMES = frozenset(v.name for v in VARIABLES)
#: ports every plant FMU must offer (SPEC section 5, minimal contract)
REQUIRED = ("u_c_x", "u_c_y", "u_c_z", "x", "y", "z")
#: outputs a plant FMU may lack (the run records them as absent, or derives the velocity)
OPTIONAL_OUTPUTS = (
    "vx",
    "vy",
    "vz",
    "m_true",
    "u_x",
    "u_y",
    "u_z",
    "saturated_x",
    "saturated_y",
    "saturated_z",
)


@dataclass(frozen=True)
class Target:
    """The FMU variable serving one of our names: ``name`` ("" = absent) and ``scale``
    (ours = scale * theirs; None: from the declared units, else 1)."""

    name: str
    scale: float | None = None


def load_mapping(path: str | Path) -> dict[str, Target]:
    """Read a mapping file (module docstring); ConfigError naming the file and the key."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"fmu map: file not found: {p}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"fmu map: {p}: not valid TOML: {exc}") from None
    table = data.get("map", data) if isinstance(data.get("map", None), dict) or "map" not in data else None
    if table is None:
        raise ConfigError(f"fmu map: {p}: [map] must be a table")
    try:
        return resolve_mapping(table)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (in {p})") from None


def _target(ours: str, value: object) -> Target:
    if value is None:
        value = ""
    if isinstance(value, Target):
        return value
    if isinstance(value, str):
        return Target(value)
    if isinstance(value, Mapping):
        unknown = set(value) - {"name", "scale"}
        if unknown:
            raise ConfigError(f"mapping: {ours}: unknown keys {sorted(unknown)} (an entry has name and scale)")
        name = value.get("name", "")
        if not isinstance(name, str):
            raise ConfigError(f"mapping: {ours}.name must be a variable name (a string), got {name!r}")
        scale = value.get("scale")
        if scale is not None:
            if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale == 0:
                raise ConfigError(f"mapping: {ours}.scale must be a finite non-zero number, got {scale!r}")
            scale = float(scale)
        return Target(name, scale)
    raise ConfigError(
        f"mapping: {ours} must map to a variable name (a string) or a table {{name, scale}}, got {value!r}"
    )


def resolve_mapping(mapping: Mapping[str, object] | str | Path | None) -> dict[str, Target]:
    """Validate a mapping (a dict, a mapping file path, or None for the identity).

    Returns ``{our_name: Target}`` for the names that are mapped ("" = absent)."""
    if mapping is None:
        return {}
    if isinstance(mapping, (str, Path)):
        return load_mapping(mapping)
    if not isinstance(mapping, Mapping):
        raise ConfigError(
            f"mapping: must be a dict our_name -> fmu_name or a TOML file path, got {type(mapping).__name__}"
        )
    out: dict[str, Target] = {}
    for ours, value in mapping.items():
        if ours not in OUR_NAMES:
            raise ConfigError(
                f"mapping: unknown name {ours!r} on our side (our names: inputs u_c_x..z, outputs x y z vx vy vz "
                f"m_true u_x.. saturated_x.., parameters as in fmu/variables.py; `fomuav fmu map-template` lists them)"
            )
        target = _target(ours, value)
        if target.name == "" and ours in REQUIRED:
            raise ConfigError(f"mapping: {ours} is a required port and cannot be mapped to '' (absent)")
        out[ours] = target
    return out


def variant_mapping(variant: str | Variant) -> dict[str, str | Target]:
    """The mapping that lets FMUPlant drive a built-in ``variant`` (e.g. ``"integer"``)."""
    var = VARIANTS[variant] if isinstance(variant, str) else variant
    m: dict[str, str | Target] = {
        ours: Target(theirs, var.scales[ours]) if ours in var.scales else theirs for ours, theirs in var.renames.items()
    }
    m.update({name: "" for name in var.omit})
    return m


def entry_toml(value: str | Target) -> str:
    """One mapping entry as TOML: a quoted name, or an inline table with the scale."""
    t = value if isinstance(value, Target) else Target(value)
    if t.scale is None or t.scale == 1.0:
        return f'"{t.name}"'
    return f'{{ name = "{t.name}", scale = {t.scale!r} }}'


def render_mapping(mapping: Mapping[str, str | Target], title: str = "") -> str:
    """A mapping as the TOML text :func:`load_mapping` reads."""
    lines = [f"# {title}"] if title else []
    lines.append("[map]")
    lines += [f"{ours} = {entry_toml(theirs)}" for ours, theirs in mapping.items()]
    return "\n".join(lines) + "\n"
