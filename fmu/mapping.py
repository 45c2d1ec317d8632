"""Port mappings: which variable of a plant FMU serves each of our variable names.

Our names are those of ``fmu/variables.py`` (``u_c_x``, ``x``, ``vx``,
``m_true``, ``alpha``, ``payload_t_1`` ...). A mapping sends some of them to
the names another FMU uses; unmapped names are looked up as they are. Mapping
a name to ``""`` says "this FMU does not have it": allowed for parameters
(the FMU keeps its own value, e.g. a fixed order) and for the optional
outputs ``m_true``, ``u_*``, ``saturated_*`` (FMUPlant then computes them
from the scenario); the inputs and the position/velocity outputs are required.

File form (``--fmu-map FILE``): a TOML file whose ``[map]`` table (or, without
one, whose top level) holds ``our_name = "their_name"`` pairs::

    [map]
    u_c_x = "F_north"
    x = "pos_north"
    alpha = ""          # the FMU has no order parameter
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path

from fomuav_link.errors import ConfigError

from .variables import VARIABLES, VARIANTS, Variant

__all__ = ["REQUIRED", "OPTIONAL_OUTPUTS", "load_mapping", "resolve_mapping", "variant_mapping", "render_mapping"]

OUR_NAMES = frozenset(v.name for v in VARIABLES)
#: ports every plant FMU must offer
REQUIRED = ("u_c_x", "u_c_y", "u_c_z", "x", "y", "z", "vx", "vy", "vz")
#: outputs FMUPlant computes from the scenario when the FMU lacks them
OPTIONAL_OUTPUTS = ("m_true", "u_x", "u_y", "u_z", "saturated_x", "saturated_y", "saturated_z")


def load_mapping(path: str | Path) -> dict[str, str]:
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


def resolve_mapping(mapping: Mapping[str, object] | str | Path | None) -> dict[str, str]:
    """Validate a mapping (a dict, a mapping file path, or None for the identity).

    Returns ``{our_name: their_name}`` for the names that differ ("" = absent)."""
    if mapping is None:
        return {}
    if isinstance(mapping, (str, Path)):
        return load_mapping(mapping)
    if not isinstance(mapping, Mapping):
        raise ConfigError(
            f"mapping: must be a dict our_name -> fmu_name or a TOML file path, got {type(mapping).__name__}"
        )
    out: dict[str, str] = {}
    for ours, theirs in mapping.items():
        if ours not in OUR_NAMES:
            raise ConfigError(
                f"mapping: unknown name {ours!r} on our side (our names: inputs u_c_x..z, outputs x y z vx vy vz "
                f"m_true u_x.. saturated_x.., parameters as in fmu/variables.py)"
            )
        if theirs is None:
            theirs = ""
        if not isinstance(theirs, str):
            raise ConfigError(f"mapping: {ours} must map to a variable name (a string), got {theirs!r}")
        if theirs == "" and ours in REQUIRED:
            raise ConfigError(f"mapping: {ours} is a required port and cannot be mapped to '' (absent)")
        out[ours] = theirs
    return out


def variant_mapping(variant: str | Variant) -> dict[str, str]:
    """The mapping that lets FMUPlant drive a built-in ``variant`` (e.g. ``"integer"``)."""
    var = VARIANTS[variant] if isinstance(variant, str) else variant
    m = dict(var.renames)
    m.update({name: "" for name in var.omit})
    return m


def render_mapping(mapping: Mapping[str, str], title: str = "") -> str:
    """A mapping as the TOML text :func:`load_mapping` reads."""
    lines = [f"# {title}"] if title else []
    lines.append("[map]")
    lines += [f'{ours} = "{theirs}"' for ours, theirs in mapping.items()]
    return "\n".join(lines) + "\n"
