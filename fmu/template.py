"""``fomuav fmu map-template PATH``: a starter mapping for any plant FMU, guessed from its names.

The output is a mapping file (fmu/mapping.py) that ``--fmu-map`` reads as it is:
a comment block listing the FMU's variables (name, causality, type, unit) and
our ports, then ``[map]`` with one line per port and parameter of ours:

- found under our own name: not written (the contract matches it already);
- guessed: ``z = { name = "pos_down", scale = -1.0 }  # guess: ...``;
- not found: commented out, ``# vx = ""  # not found: derived from x`` (a required
  port not found stays commented with ``REQUIRED`` and the run refuses until it is filled in).

Guessing (on the FMU's names split into lower-case words, camelCase too):
the axis is ``x|north|n|1``, ``y|east|e|2``, ``z|up|u|alt|height|3`` or, with
sign -1, ``down|d``; the kind comes from causality and type (a Real input is
the commanded force ``u_c_*``; a Real output with ``vel|velocity|v|speed`` a
velocity, with ``force|f|thrust|applied`` the applied force, ``mass|m`` without
axis the true mass, anything else with an axis a position; a Boolean output
with ``sat|saturated|clip|limit`` a saturation flag); parameters only by name
(case-insensitive). The scale is the sign times the factor of a declared unit
(:data:`fmu.contract.UNIT_FACTORS`, e.g. kN -> 1000). Every guess is a
suggestion: read it before using it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .contract import UNIT_FACTORS, read_plant_fmu
from .mapping import OPTIONAL_OUTPUTS, REQUIRED, Target, entry_toml
from .variables import VARIABLES

__all__ = ["Guess", "guess_mapping", "render_template"]

_AXIS_WORDS = {
    "x": ("x", 1.0),
    "north": ("x", 1.0),
    "n": ("x", 1.0),
    "1": ("x", 1.0),
    "y": ("y", 1.0),
    "east": ("y", 1.0),
    "e": ("y", 1.0),
    "2": ("y", 1.0),
    "z": ("z", 1.0),
    "up": ("z", 1.0),
    "u": ("z", 1.0),
    "alt": ("z", 1.0),
    "altitude": ("z", 1.0),
    "height": ("z", 1.0),
    "3": ("z", 1.0),
    "down": ("z", -1.0),
    "d": ("z", -1.0),
}
_VELOCITY = {"vel", "velocity", "v", "speed", "xdot", "dx"}
_FORCE = {"force", "f", "thrust", "applied"}
_MASS = {"mass", "m"}
_SAT = {"sat", "saturated", "saturation", "clip", "clipped", "limit", "limited"}
_OUR_UNIT = {v.name: v.unit for v in VARIABLES}
_DESCRIPTION = {v.name: v.description for v in VARIABLES}


@dataclass(frozen=True)
class Guess:
    """Our name ``ours`` served by the FMU's ``theirs`` with ``scale`` (ours = scale * theirs),
    and ``why`` (the words that decided)."""

    ours: str
    theirs: str
    scale: float
    why: str


def words(name: str) -> list[str]:
    """``"F_appliedDown[3]"`` -> ``["f", "applied", "down", "3"]``."""
    spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    return [w.lower() for w in re.split(r"[^A-Za-z0-9]+", spaced) if w]


def _axis(ws: list[str]) -> tuple[str, float] | None:
    hits = [_AXIS_WORDS[w] for w in ws if w in _AXIS_WORDS]
    return hits[-1] if hits else None  # the last axis word: "vel_n" / "pos_down"


def _kind(var, ws: list[str]) -> str | None:
    real = var.type in ("Real", "Float64")
    if var.causality == "input" and real:
        return "u_c_"
    if var.causality == "output" and var.type == "Boolean":
        return "saturated_" if _SAT.intersection(ws) else None
    if var.causality != "output" or not real:
        return None
    if _VELOCITY.intersection(ws):
        return "v"
    if _FORCE.intersection(ws):
        return "u_"
    return ""  # a position


def _unit_factor(ours: str, var) -> float:
    conv = UNIT_FACTORS.get(getattr(var, "unit", None) or "")
    return conv[1] if conv is not None and conv[0] == _OUR_UNIT[ours] else 1.0


def guess_mapping(md) -> dict[str, Guess]:
    """Our name -> the guessed FMU variable (module docstring); names the FMU has as ours are
    left out (the contract matches them)."""
    by_name = {v.name for v in md.modelVariables}
    out: dict[str, Guess] = {}
    taken = set(by_name) & {v.name for v in VARIABLES}
    for var in md.modelVariables:
        if var.name in taken:
            continue
        ws = words(var.name)
        if var.causality == "parameter":
            for ours in (v.name for v in VARIABLES if v.causality == "parameter"):
                if ours.lower() == var.name.lower() and ours not in by_name and ours not in out:
                    out[ours] = Guess(ours, var.name, 1.0, "same name, other case")
            continue
        kind = _kind(var, ws)
        if kind is None:
            continue
        axis = _axis(ws)
        if kind == "" and axis is None:
            if _MASS.intersection(ws) and var.causality == "output":
                ours, sign, why = "m_true", 1.0, "mass"
            else:
                continue
        elif axis is None:
            continue
        else:
            ours = f"{kind}{axis[0]}"
            sign = axis[1] if kind != "saturated_" else 1.0
            why = (
                f"{'input force' if kind == 'u_c_' else {'': 'position', 'v': 'velocity', 'u_': 'applied force', 'saturated_': 'saturation flag'}[kind]}, axis {axis[0]}"
                + (" (down: sign -1)" if sign < 0 else "")
            )
        if ours in out or ours in by_name:
            continue
        factor = _unit_factor(ours, var)
        if factor != 1.0:
            why += f", unit {var.unit} (x {factor:g})"
        out[ours] = Guess(ours, var.name, sign * factor, why)
    return out


def render_template(path: str | Path) -> str:
    """The starter mapping file for the FMU at ``path`` (module docstring)."""
    md = read_plant_fmu(path)
    guesses = guess_mapping(md)
    have = {v.name for v in md.modelVariables}
    lines = [
        f"# fomuav plant-FMU mapping for {Path(path).name} ({md.modelName}, FMI {md.fmiVersion})",
        "# generated by `fomuav fmu map-template`: every line is a guess, check it. Use it with",
        "# --fmu-map FILE, or paste the [map] entries into the scenario's [plant.fmu.map].",
        '# Entry: our_name = "their_name" or { name = "their_name", scale = S } with ours = S * theirs.',
        "#",
        "# The FMU's variables:",
    ]
    for v in md.modelVariables:
        if v.causality in ("input", "output"):
            unit = f" [{v.unit}]" if getattr(v, "unit", None) else ""
            lines.append(f"#   {v.name}: {v.causality} {v.type}{unit}")
    params = [v.name for v in md.modelVariables if v.causality == "parameter"]
    lines.append(f"#   parameters ({len(params)}):")
    for i in range(0, len(params), 8):
        lines.append("#     " + " ".join(params[i : i + 8]))
    lines += ["#", "# Our ports (required: u_c_x/y/z in, x/y/z out; every other name is optional):"]
    for v in VARIABLES:
        if v.causality in ("input", "output"):
            unit = f" [{v.unit}]" if v.unit else ""
            req = "  REQUIRED" if v.name in REQUIRED else ""
            lines.append(f"#   {v.name}: {v.causality} {v.type}{unit}, {v.description}{req}")
    lines += ["#   (parameters: see `fomuav fmu info` of our FMU or fmu/variables.py)", "", "[map]"]
    for v in VARIABLES:
        ours = v.name
        if ours in have:
            continue
        g = guesses.get(ours)
        if g is not None:
            lines.append(f"{ours} = {entry_toml(Target(g.theirs, g.scale))}  # guess: {g.why}")
        elif ours in REQUIRED:
            lines.append(f'# {ours} = ""  # REQUIRED, no match found: name the FMU variable that is {ours}')
        elif ours in OPTIONAL_OUTPUTS or v.causality == "input":
            lines.append(f'# {ours} = ""  # not found: absent ({_DESCRIPTION[ours]})')
    return "\n".join(lines) + "\n"
