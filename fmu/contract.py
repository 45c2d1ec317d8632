"""The plant-FMU contract: what a swapped FMU must offer, what it lacks, what the run does instead.

Minimal contract (SPEC section 5): inputs ``u_c_x, u_c_y, u_c_z`` (commanded
force, N, NEU) and outputs ``x, y, z`` (m, NEU) are required; the outputs
``vx..vz`` (a-order velocity), ``m_true``, ``u_x..u_z`` (applied force),
``saturated_x..z`` and every parameter are optional. :func:`resolve_contract`
matches our names against an FMU's modelDescription (the contract name, else
the mapping, ``fmu/mapping.py``) and returns a :class:`PlantContract`: the value
reference and scale of every port found, and one :class:`ContractRow` per
feature the FMU lacks (what is missing, what the run does instead). The run
prints that table once at start, writes it to the run directory
(``plant_contract.md``) and to ``report.md``; ``--strict`` refuses any FMU
with a row (:meth:`PlantContract.check_strict`, exit 2).

What the run does instead, never computing a signal the FMU does not give:

- a missing parameter group (payload schedule, bias, disturbance, saturation,
  effectiveness, order, ...): not applied, the FMU keeps its own behaviour;
- ``vx..vz``: derived from the FMU's positions by the Caputo derivative
  ``D^a x`` (L1 scheme, the scenario's order ``a``), flagged as derived;
- ``m_true``, ``u_x..z``, ``saturated_*``: recorded as absent (NaN, resp. False,
  with the series named in ``RunResult.absent``); the metrics that need them
  say "not measured".

Units: where the mapping gives no scale and the FMU declares a unit that
:data:`UNIT_FACTORS` converts to ours (``kN`` -> N times 1000, ``mm`` -> m times
0.001 ...), that factor is the scale; a declared unit of another dimension is
an error naming the port.

:func:`read_plant_fmu` opens an FMU file for the contract and refuses, with a
:class:`~fomuav_link.errors.BadFMUError` (exit 2), whatever cannot serve: no
file, not a zip, no or a broken modelDescription.xml, model exchange only,
an FMI version other than 2.0 / 3.0, no binary for this platform.
"""

from __future__ import annotations

import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fomuav_link.errors import BadFMUError, FMUVariableError

from .mapping import OPTIONAL_OUTPUTS, REQUIRED, Target
from .variables import VARIABLES

__all__ = [
    "UNIT_FACTORS",
    "INPUTS",
    "POSITION_OUTPUTS",
    "Port",
    "ContractRow",
    "PlantContract",
    "read_plant_fmu",
    "binary_dir",
    "resolve_contract",
]

INPUTS = ("u_c_x", "u_c_y", "u_c_z")
POSITION_OUTPUTS = ("x", "y", "z")
_VAR = {v.name: v for v in VARIABLES}

#: declared unit -> (our unit, factor): ours = factor * theirs
UNIT_FACTORS: dict[str, tuple[str, float]] = {
    "N": ("N", 1.0),
    "kN": ("N", 1000.0),
    "mN": ("N", 0.001),
    "m": ("m", 1.0),
    "km": ("m", 1000.0),
    "cm": ("m", 0.01),
    "mm": ("m", 0.001),
    "kg": ("kg", 1.0),
    "g": ("kg", 0.001),
    "s": ("s", 1.0),
    "ms": ("s", 0.001),
    "m/s": ("m/s^a", 1.0),  # for an integer-order FMU the a-order velocity is the velocity
    "m/s^a": ("m/s^a", 1.0),
    "m/s2": ("m/s2", 1.0),
    "m/s^2": ("m/s2", 1.0),
    "rad": ("rad", 1.0),
    "rad/s": ("rad/s", 1.0),
    "1": ("1", 1.0),
}


@dataclass(frozen=True)
class Port:
    """One of our names served by the FMU: its variable ``theirs``, value reference ``vr``,
    FMI type and ``scale`` (ours = scale * theirs)."""

    ours: str
    theirs: str
    vr: int
    type: str
    scale: float = 1.0


@dataclass(frozen=True)
class ContractRow:
    """One line of the table: ``item`` (what), ``missing`` (our names the FMU does not offer, or
    what it offers instead), ``instead`` (what the run does); ``kind`` "missing" (a feature the
    FMU lacks: ``--strict`` refuses it) or "note" (a conversion, an unknown unit)."""

    item: str
    missing: str
    instead: str
    kind: str = "missing"


def _params(prefix: str) -> tuple[str, ...]:
    return tuple(v.name for v in VARIABLES if v.causality == "parameter" and v.name.startswith(prefix))


# parameter groups: (item, our names, what the run does without them)
_PARAMETER_FEATURES: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("fractional order", ("alpha",), "the FMU's own order; the controllers still assume the scenario's"),
    ("gravity", ("g",), "the FMU's own gravity"),
    ("airframe mass", ("m_u",), "the FMU's own mass"),
    ("actuator effectiveness (faults)", _params("effectiveness_"), "not applied: the FMU's own actuator"),
    ("saturation", _params("sat_"), "not applied by the FMU: its own limits, if any"),
    ("initial state", _params("x0_") + _params("v0_"), "the FMU's own initial state (read at k = 0)"),
    ("payload schedule", ("n_payload",) + _params("payload_"), "not applied: the FMU's own mass throughout"),
    ("bias", _params("n_bias_") + _params("bias_"), "not applied: no actuator bias"),
    ("disturbance", _params("n_dist_") + _params("dist_"), "not applied: no disturbance force"),
    ("internal step", ("h",), "the FMU's own internal step"),
    ("fractional memory", ("memory_soe", "soe_tol", "soe_horizon"), "the FMU's own"),
)

# optional outputs: (item, our names, the series of RunResult it feeds or None, what the run does)
_OUTPUT_FEATURES: tuple[tuple[str, tuple[str, ...], str | None, str], ...] = (
    (
        "a-order velocity",
        ("vx", "vy", "vz"),
        None,
        "derived from x: Caputo D^a x (L1 scheme, the scenario's a), not the FMU's state",
    ),
    ("true mass", ("m_true",), "m_true", "recorded as absent (NaN); payload-error metrics: not measured"),
    (
        "applied force",
        ("u_x", "u_y", "u_z"),
        "u_applied",
        "recorded as absent (NaN); applied-force metrics: not measured",
    ),
    (
        "saturation flags",
        ("saturated_x", "saturated_y", "saturated_z"),
        "saturated",
        "recorded as absent; saturation metrics: not measured",
    ),
)


def _names(names: Iterable[str], limit: int = 6) -> str:
    names = list(names)
    shown = ", ".join(f"`{n}`" for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


@dataclass
class PlantContract:
    """The contract of one FMU for one scenario: ports found and rows of what it lacks.

    Fields: ``fmu`` (a label: the model name and file), ``inputs`` (3 :class:`Port`, x y z),
    ``positions`` (3), ``outputs`` (our optional output name -> Port, only those found),
    ``params`` (our parameter name -> Port, only those found), ``rows``, ``absent`` (names of
    the RunResult series the FMU does not give: among ``m_true``, ``u_applied``, ``saturated``),
    ``derived_velocity`` (True when ``vx..vz`` are derived from x)."""

    fmu: str
    inputs: tuple[Port, ...]
    positions: tuple[Port, ...]
    outputs: dict[str, Port]
    params: dict[str, Port]
    rows: list[ContractRow] = field(default_factory=list)
    absent: tuple[str, ...] = ()
    derived_velocity: bool = False

    def markdown(self) -> str:
        """The table as Markdown (``plant_contract.md``, the report's section)."""
        from fomuav_link.report import contract_markdown

        return contract_markdown(self.to_dict()["rows"], self.fmu)

    def text(self) -> str:
        """The table as plain lines for a terminal."""
        if not self.rows:
            return f"plant FMU {self.fmu}: offers every port and parameter of the contract"
        w = max(len(r.item) for r in self.rows)
        n = sum(r.kind == "missing" for r in self.rows)
        lines = [f"plant FMU {self.fmu} lacks {n} feature(s) of the contract:"]
        for r in self.rows:
            what = r.missing.replace("`", "")
            if r.kind == "missing":
                lines.append(f"  {r.item:<{w}}  missing {what}; instead: {r.instead}")
            else:
                lines.append(f"  {r.item:<{w}}  {what}: {r.instead}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``fmu``, ``rows`` (item, missing, instead), ``absent``, ``derived_velocity``."""
        return {
            "fmu": self.fmu,
            "rows": [r.__dict__.copy() for r in self.rows],
            "absent": list(self.absent),
            "derived_velocity": self.derived_velocity,
        }

    def check_strict(self) -> None:
        """``--strict``: BadFMUError (exit 2) naming every missing feature, if there is any."""
        missing = [r for r in self.rows if r.kind == "missing"]
        if missing:
            raise BadFMUError(
                f"--strict: the plant FMU {self.fmu} does not fulfil the whole contract: "
                + "; ".join(f"{r.item} (missing {r.missing.replace('`', '')})" for r in missing)
            )


def binary_dir(fmi_version: str) -> str:
    """The binaries/ folder of this platform for an FMI version (``linux64``, ``x86_64-linux`` ...)."""
    import fmpy

    return fmpy.platform_tuple if fmi_version.startswith("3") else fmpy.platform


def read_plant_fmu(path: str | Path):
    """The fmpy model description of a co-simulation FMU at ``path`` (FMI 2.0 or 3.0) with a
    binary for this platform; BadFMUError naming what is wrong otherwise (module docstring)."""
    import fmpy

    p = Path(path)
    if not p.is_file():
        raise BadFMUError(f"--plant: FMU not found: {p}")
    if not zipfile.is_zipfile(p):
        raise BadFMUError(f"--plant: {p} is not an FMU: not a zip archive")
    with zipfile.ZipFile(p) as zf:
        names = set(zf.namelist())
    if "modelDescription.xml" not in names:
        raise BadFMUError(f"--plant: {p} is not an FMU: no modelDescription.xml in the archive")
    try:
        md = fmpy.read_model_description(str(p))
    except Exception as exc:  # fmpy raises bare exceptions for bad xml
        raise BadFMUError(f"--plant: {p}: cannot read modelDescription.xml: {exc}") from None
    if md.fmiVersion not in ("2.0",) and not str(md.fmiVersion).startswith("3."):
        raise BadFMUError(f"--plant: {p}: FMI version {md.fmiVersion!r} is not supported (need 2.0 or 3.0)")
    if md.coSimulation is None:
        kinds = [k for k in ("modelExchange", "scheduledExecution") if getattr(md, k, None) is not None]
        raise BadFMUError(
            f"--plant: {p}: not a co-simulation FMU (it offers only {' and '.join(kinds) or 'no interface'}); "
            "the plant must step itself (fmi2DoStep / fmi3DoStep)"
        )
    ident = md.coSimulation.modelIdentifier
    folder = binary_dir(md.fmiVersion)
    suffix = {"linux64": ".so", "x86_64-linux": ".so", "darwin64": ".dylib", "x86_64-darwin": ".dylib"}.get(
        folder, ".dll"
    )
    if f"binaries/{folder}/{ident}{suffix}" not in names:
        offered = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise BadFMUError(
            f"--plant: {p}: no binary for this platform (need binaries/{folder}/{ident}{suffix}; "
            f"the FMU has {', '.join(offered) or 'no binaries'})"
        )
    return md


def _unit_scale(ours: str, var, target: Target | None) -> float:
    if target is not None and target.scale is not None:
        return target.scale
    our_unit = _VAR[ours].unit
    their_unit = getattr(var, "unit", None) or getattr(getattr(var, "declaredType", None), "unit", None)
    if our_unit is None or not their_unit:
        return 1.0
    conv = UNIT_FACTORS.get(their_unit)
    if conv is None:
        return 1.0  # a unit we do not know: taken as ours (the table says so)
    unit, factor = conv
    if unit != our_unit:
        raise FMUVariableError(
            f"{ours!r} -> {var.name!r}: the FMU declares unit {their_unit!r}, ours is {our_unit!r}; "
            f"map it with an explicit scale ({ours} = {{ name = {var.name!r}, scale = ... }}) if that is meant"
        )
    return factor


def resolve_contract(md, mapping: Mapping[str, Target], param_names: Iterable[str], label: str = "") -> PlantContract:
    """Match our names against ``md`` (fmpy model description) with ``mapping`` (fmu/mapping.py).

    ``param_names``: the parameters the scenario sets (``vehicle_params`` keys). Raises
    FMUVariableError (exit 2) for a required port that is missing or mistyped, and for a
    mapped name that the FMU does not have; returns the contract otherwise."""
    by_name = {v.name: v for v in md.modelVariables}
    problems: list[str] = []
    notes: list[ContractRow] = []
    causality_of = {"input": {"input"}, "output": {"output"}, "parameter": {"parameter"}}

    def find(ours: str) -> Port | None:
        target = mapping.get(ours)
        theirs = ours if target is None else target.name
        if theirs == "":
            return None
        want_c = _VAR[ours].causality
        var = by_name.get(theirs)
        if var is None:
            if target is not None or ours in REQUIRED:
                problems.append(f"{ours!r} -> {theirs!r}: no such variable")
            return None
        fmi_type = {"Float64": "Real", "Int32": "Integer"}.get(var.type, var.type)  # FMI 3.0 names
        want_t = _VAR[ours].type
        wrong = None
        if fmi_type != want_t:
            wrong = f"has type {var.type}, expected {want_t}"
        elif var.causality not in causality_of[want_c]:
            wrong = f"has causality {var.causality}, expected {want_c}"
        if wrong is not None:
            if target is not None or ours in REQUIRED:
                problems.append(f"{ours!r} -> {theirs!r}: {wrong}")
            else:  # a same-named variable of another kind: not ours; the table says so
                notes.append(ContractRow(f"`{ours}`", f"the FMU's `{theirs}` {wrong}", "not used", "note"))
            return None
        try:
            scale = _unit_scale(ours, var, target)
        except FMUVariableError as exc:
            problems.append(str(exc))
            return None
        if want_t != "Real" and scale != 1.0:
            problems.append(f"{ours!r} -> {theirs!r}: a {want_t} variable takes no scale")
            return None
        return Port(ours, theirs, var.valueReference, var.type, scale)

    inputs = tuple(find(n) for n in INPUTS)
    positions = tuple(find(n) for n in POSITION_OUTPUTS)
    outputs = {n: p for n in OPTIONAL_OUTPUTS if (p := find(n)) is not None}
    wanted = set(param_names)
    params = {n: p for n in sorted(wanted) if (p := find(n)) is not None}
    if problems:
        offered = ", ".join(f"{v.name} ({v.causality} {v.type})" for v in md.modelVariables)
        raise FMUVariableError(
            f"FMU {label or md.modelName!r} does not fulfil the plant contract: {'; '.join(problems)}. "
            f"Required: inputs u_c_x/y/z (N, NEU), outputs x, y, z (m, NEU); everything else is optional. "
            f"Map names with --fmu-map FILE or [plant.fmu.map] (start one with `fomuav fmu map-template PATH`). "
            f"The FMU offers: {offered}"
        )
    rows: list[ContractRow] = []
    absent: list[str] = []
    derived = False
    for item, names, series, instead in _OUTPUT_FEATURES:
        missing = [n for n in names if n not in outputs]
        if not missing:
            continue
        if series is None:  # velocity: all three derived if any is missing
            derived = True
            for n in names:
                outputs.pop(n, None)
        else:
            absent.append(series)
            for n in names:
                outputs.pop(n, None)
        rows.append(ContractRow(item, f"outputs {_names(missing)}", instead))
    for item, names, instead in _PARAMETER_FEATURES:
        needed = [n for n in names if n in wanted]
        missing = [n for n in needed if n not in params]
        if not missing:
            continue
        partly = len(missing) < len(needed)
        rows.append(
            ContractRow(
                item + (" (partly)" if partly else ""),
                f"parameters {_names(missing)}",
                instead if not partly else f"only the parameters it has are set; {instead} for the others",
            )
        )
    scaled = [p for p in (*inputs, *positions, *outputs.values(), *params.values()) if p.scale != 1.0]
    if scaled:
        conv = ", ".join(f"{p.ours} = {p.scale:g} * {p.theirs}" for p in scaled)
        rows.append(ContractRow("conversions", conv, "applied at every exchange (sign/scale per port)", "note"))
    unknown_units = sorted(
        {
            v.unit
            for p in (*inputs, *positions, *outputs.values())
            if (v := by_name[p.theirs]).unit and v.unit not in UNIT_FACTORS
        }
    )
    if unknown_units:
        rows.append(
            ContractRow("units", f"unknown units {', '.join(unknown_units)}", "taken as ours (scale 1)", "note")
        )
    rows += notes
    return PlantContract(
        fmu=label or md.modelName,
        inputs=inputs,  # type: ignore[arg-type]  (all found, else raised above)
        positions=positions,  # type: ignore[arg-type]
        outputs=outputs,
        params=params,
        rows=rows,
        absent=tuple(absent),
        derived_velocity=derived,
    )
