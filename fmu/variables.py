"""The plant FMU's variables, in one table: the source of the modelDescription and of the C header.

Every variable has a value reference (its index in the FMU's array of its
type), a name, a causality, a unit and a start value. ``render_header()``
writes ``sources/variables.h`` (committed; a test checks it is in sync) and
``render_model_description(variant, guid)`` writes ``modelDescription.xml``
for a :class:`Variant` (the FractionalUAVPlant itself, or the same sources
under other port names and another modelIdentifier, see ``VARIANTS``).

Fixed maximum counts (C arrays): ``MAX_PAYLOAD`` payload breakpoints
(``n_payload`` used), ``MAX_TERMS`` sinusoid terms per axis for the bias and
for the disturbance (``n_bias_x`` ... ``n_dist_z`` used). Indices in names
are 1-based (``payload_t_1`` is the first breakpoint).

Units: s, N, kg, m, m/s2, rad, rad/s, 1 and ``m/s^a``, the unit of the
a-order velocity ``v = D^a x`` (``a`` the fractional order ``alpha``). FMI 2.0
base-unit exponents are integers, so ``m/s^a`` is declared by name without a
``BaseUnit`` (fmpy's validation accepts it); for ``alpha = 1`` it is m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.sax.saxutils import escape

__all__ = [
    "MAX_PAYLOAD",
    "MAX_TERMS",
    "AXES",
    "Var",
    "Variant",
    "VARIABLES",
    "VARIANTS",
    "PORT_NAMES",
    "variables_of",
    "render_header",
    "render_model_description",
    "render_model_description3",
    "fmi3_vr",
    "xml_value",
]

MAX_PAYLOAD = 8
MAX_TERMS = 4
AXES = ("x", "y", "z")

UNITS = ("s", "N", "kg", "m", "m/s2", "m/s^a", "rad", "rad/s", "1")


@dataclass(frozen=True)
class Var:
    """One scalar variable. ``type`` Real | Integer | Boolean; ``vr`` its index among its type."""

    name: str
    type: str
    vr: int
    causality: str
    description: str
    unit: str | None = None
    start: float | int | bool | None = None
    min: float | int | None = None
    max: float | int | None = None

    @property
    def c_name(self) -> str:
        return f"VR_{self.name.upper()}"


def _table() -> tuple[Var, ...]:
    counters = {"Real": 0, "Integer": 0, "Boolean": 0}
    out: list[Var] = []

    def add(name, type_, causality, description, unit=None, start=None, vmin=None, vmax=None):
        out.append(Var(name, type_, counters[type_], causality, description, unit, start, vmin, vmax))
        counters[type_] += 1

    # inputs and outputs first (the ports another plant FMU must offer, possibly under other names)
    for ax in AXES:
        add(f"u_c_{ax}", "Real", "input", f"commanded force, {ax} axis NEU", "N", 0.0)
    for ax in AXES:
        add(ax, "Real", "output", f"position, {ax} axis NEU", "m")
    for ax in AXES:
        add(f"v{ax}", "Real", "output", f"a-order velocity D^a x, {ax} axis NEU", "m/s^a")
    add("m_true", "Real", "output", "true total mass m_u + m_p(t)", "kg")
    for ax in AXES:
        add(f"u_{ax}", "Real", "output", f"applied force sat(G u_c + f(t)) at the output time, {ax} axis", "N")
    for ax in AXES:
        add(f"saturated_{ax}", "Boolean", "output", f"the applied force hit a bound, {ax} axis")
    # model constants
    add("alpha", "Real", "parameter", "fractional order a, 0 < a <= 1", "1", 0.9, 0.0, 1.0)
    add("g", "Real", "parameter", "gravity", "m/s2", 9.81, 0.0)
    add("m_u", "Real", "parameter", "airframe mass", "kg", 1.5, 0.0)
    for ax, i in zip(AXES, range(3)):
        add(f"effectiveness_{ax}", "Real", "parameter", f"actuator effectiveness G_{i + 1}{i + 1}", "1", 1.0, 0.0, 1.0)
    for ax, lo, hi in zip(AXES, (-5.0, -5.0, 0.0), (5.0, 5.0, 45.0)):
        add(f"sat_lower_{ax}", "Real", "parameter", f"lower force bound, {ax} axis", "N", lo)
        add(f"sat_upper_{ax}", "Real", "parameter", f"upper force bound, {ax} axis", "N", hi)
    for ax in AXES:
        add(f"x0_{ax}", "Real", "parameter", f"initial position, {ax} axis", "m", 0.0)
    for ax in AXES:
        add(f"v0_{ax}", "Real", "parameter", f"initial a-order velocity, {ax} axis", "m/s^a", 0.0)
    # payload schedule
    add("n_payload", "Integer", "parameter", "number of payload breakpoints used", None, 1, 1, MAX_PAYLOAD)
    for i in range(1, MAX_PAYLOAD + 1):
        add(f"payload_t_{i}", "Real", "parameter", f"payload breakpoint {i}: start time", "s", 0.0, 0.0)
        add(f"payload_mass_{i}", "Real", "parameter", f"payload breakpoint {i}: target mass", "kg", 0.0, 0.0)
        add(
            f"payload_ramp_{i}", "Real", "parameter", f"payload breakpoint {i}: ramp duration (0 = step)", "s", 0.0, 0.0
        )
    # bias f(t) and disturbance d(t): sums of amp * fn(omega t + phase) per axis
    for sig, what in (("bias", "actuator bias f(t)"), ("dist", "disturbance d(t)")):
        for ax in AXES:
            add(f"n_{sig}_{ax}", "Integer", "parameter", f"number of {what} terms, {ax} axis", None, 0, 0, MAX_TERMS)
            for i in range(1, MAX_TERMS + 1):
                p = f"{sig}_{ax}_{i}"
                add(f"{p}_amp", "Real", "parameter", f"{what} term {i}, {ax} axis: amplitude", "N", 0.0)
                add(f"{p}_omega", "Real", "parameter", f"{what} term {i}, {ax} axis: angular frequency", "rad/s", 0.0)
                add(f"{p}_phase", "Real", "parameter", f"{what} term {i}, {ax} axis: phase", "rad", 0.0)
                add(
                    f"{p}_cos",
                    "Boolean",
                    "parameter",
                    f"{what} term {i}, {ax} axis: cos (true) or sin (false)",
                    None,
                    False,
                )
    # numerics
    add("h", "Real", "parameter", "internal plant step; a communication step is a whole number of h", "s", 0.001, 0.0)
    add(
        "memory_soe",
        "Boolean",
        "parameter",
        "fractional memory: sum of exponentials (true) or full (false)",
        None,
        True,
    )
    add("soe_tol", "Real", "parameter", "relative kernel tolerance of the sum of exponentials", "1", 1e-10, 0.0)
    add("soe_horizon", "Real", "parameter", "time span the SOE table covers (0: stopTime or 3600 s)", "s", 0.0, 0.0)
    return tuple(out)


VARIABLES: tuple[Var, ...] = _table()

#: our names of the ports (inputs and outputs), in the order FMUPlant uses them
PORT_NAMES: tuple[str, ...] = tuple(v.name for v in VARIABLES if v.causality in ("input", "output"))


@dataclass(frozen=True)
class Variant:
    """An FMU built from these sources: ``model_identifier``, ``renames`` (our name -> its name),
        ``omit`` (parameters it does not expose), ``scales`` (our name -> sign/scale of its port,
    ours = scale * theirs, e.g. -1 for a NED "down" port), ``units`` (unit name -> the unit this variant
        declares instead, e.g. m/s^a -> m/s for a = 1) and C ``defines``."""

    model_identifier: str
    description: str
    renames: dict[str, str] = field(default_factory=dict)
    omit: tuple[str, ...] = ()
    units: dict[str, str] = field(default_factory=dict)
    defines: tuple[str, ...] = ()
    scales: dict[str, float] = field(default_factory=dict)

    def unit_of(self, unit: str | None) -> str | None:
        return None if unit is None else self.units.get(unit, unit)

    def name_of(self, ours: str) -> str:
        return self.renames.get(ours, ours)


_INTEGER_RENAMES = {
    "u_c_x": "F_north",
    "u_c_y": "F_east",
    "u_c_z": "F_up",
    "x": "pos_north",
    "y": "pos_east",
    "z": "pos_up",
    "vx": "vel_north",
    "vy": "vel_east",
    "vz": "vel_up",
    "m_true": "mass",
    "u_x": "F_applied_north",
    "u_y": "F_applied_east",
    "u_z": "F_applied_up",
    "saturated_x": "clip_north",
    "saturated_y": "clip_east",
    "saturated_z": "clip_up",
}

# NED ports (x north, y east, z down) under other names: the mapping test of `fmu map-template`
_NED_RENAMES = {
    "u_c_x": "F_north",
    "u_c_y": "F_east",
    "u_c_z": "F_down",
    "x": "pos_north",
    "y": "pos_east",
    "z": "pos_down",
    "vx": "vel_north",
    "vy": "vel_east",
    "vz": "vel_down",
    "m_true": "mass",
    "u_x": "F_applied_north",
    "u_y": "F_applied_east",
    "u_z": "F_applied_down",
    "saturated_x": "clip_north",
    "saturated_y": "clip_east",
    "saturated_z": "clip_down",
}

VARIANTS: dict[str, Variant] = {
    "fractional": Variant(
        "FractionalUAVPlant",
        "Fractional-order (Caputo, 0 < a < 1) translational UAV plant with payload, actuator faults, "
        "saturation and disturbance (fomuav-link, SPEC section 2)",
    ),
    "integer": Variant(
        "IntegerUAVPlant",
        "Integer-order (a = 1) translational UAV plant, other port names (fomuav-link swap test)",
        renames=_INTEGER_RENAMES,
        omit=("alpha",),
        units={"m/s^a": "m/s"},
        defines=("FOMUAV_FIXED_ALPHA=1.0",),
    ),
    "ned": Variant(
        "NedUAVPlant",
        "The fractional plant with NED ports under other names (z down: F_down, pos_down, vel_down; "
        "parameters as FractionalUAVPlant, NEU) (fomuav-link mapping test)",
        renames=_NED_RENAMES,
        defines=("FOMUAV_NED",),
        scales={"u_c_z": -1.0, "z": -1.0, "vz": -1.0, "u_z": -1.0},
    ),
}


def variables_of(variant: Variant) -> tuple[tuple[Var, str], ...]:
    """(variable, name in this variant) for every variable the variant exposes."""
    return tuple((v, variant.name_of(v.name)) for v in VARIABLES if v.name not in variant.omit)


def render_header() -> str:
    """The C header with one ``#define VR_<NAME> <vr>`` per variable and the counts."""
    lines = [
        "/* Generated by fmu/variables.py (render_header): value references of the plant FMU. */",
        "/* Do not edit by hand; tests/fmu checks it is in sync with the Python table. */",
        "#ifndef FOMUAV_VARIABLES_H",
        "#define FOMUAV_VARIABLES_H",
        "",
        f"#define MAX_PAYLOAD {MAX_PAYLOAD}",
        f"#define MAX_TERMS {MAX_TERMS}",
    ]
    for t in ("Real", "Integer", "Boolean"):
        n = sum(1 for v in VARIABLES if v.type == t)
        lines.append(f"#define N_{t.upper()} {n}")
    lines.append("")
    for v in VARIABLES:
        lines.append(f"#define {v.c_name} {v.vr}")
    lines.append("")
    lines.append("/* start values, indexed by value reference (outputs: 0) */")
    for t, _c_type in (("Real", "double"), ("Integer", "int"), ("Boolean", "int")):
        starts = [_c_value(v.start) for v in VARIABLES if v.type == t]
        lines.append(f"#define {t.upper()}_STARTS {{{', '.join(starts)}}}")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _c_value(value) -> str:
    if value is None or value is False:
        return "0"
    if value is True:
        return "1"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def xml_value(value) -> str:
    """A start value, bound or parameter value as modelDescription / SSP XML text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


#: unit name -> its BaseUnit exponents (modelDescription UnitDefinitions)
BASE_UNITS = {
    "s": 's="1"',
    "N": 'kg="1" m="1" s="-2"',
    "kg": 'kg="1"',
    "m": 'm="1"',
    "m/s2": 'm="1" s="-2"',
    "rad": 'rad="1"',
    "rad/s": 'rad="1" s="-1"',
    "m/s": 'm="1" s="-1"',
    "N.s/m": 'kg="1" s="-1"',
    "1": "",
}


def _units_and_categories(variant: Variant) -> list[str]:
    """<UnitDefinitions> and <LogCategories> (the same in FMI 2.0 and 3.0)."""
    lines = ["  <UnitDefinitions>"]
    for u in sorted({variant.unit_of(u) for u in UNITS}):
        if BASE_UNITS.get(u):
            lines.append(f'    <Unit name="{escape(u)}"><BaseUnit {BASE_UNITS[u]}/></Unit>')
        else:
            lines.append(f'    <Unit name="{escape(u)}"/>')
    return lines + [
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors: bad parameters, bad step sizes, bad states"/>',
        '    <Category name="logStatusWarning" description="warnings"/>',
        '    <Category name="logAll" description="every call"/>',
        "  </LogCategories>",
    ]


def _description(v: Var, variant: Variant) -> str:
    """The variable's description in ``variant`` (a port whose sign it flips says so)."""
    scale = variant.scales.get(v.name, 1.0)
    return v.description if scale == 1.0 else f"{v.description.replace(' NEU', '')}, times {scale:g} (NED: down)"


def _value_attributes(v: Var, variant: Variant) -> list[str]:
    """unit, min, max and start of a variable (FMI 2.0 and 3.0 alike; outputs have no start)."""
    out = []
    if v.unit is not None:
        out.append(f'unit="{escape(variant.unit_of(v.unit))}"')
    if v.min is not None:
        out.append(f'min="{xml_value(v.min)}"')
    if v.max is not None:
        out.append(f'max="{xml_value(v.max)}"')
    if v.start is not None and v.causality != "output":
        out.append(f'start="{xml_value(v.start)}"')
    return out


#: FMI 3.0 value references are unique over all variables: type base + the FMI 2.0 index
#: (the rule of sources/fmi3_cs.c)
FMI3_VR_BASE = {"Real": 0, "Integer": 1000, "Boolean": 2000}
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
FMI3_VR_TIME = 3000


def fmi3_vr(v: Var) -> int:
    """The FMI 3.0 value reference of ``v``."""
    return FMI3_VR_BASE[v.type] + v.vr


def render_model_description3(variant: Variant, guid: str) -> str:
    """modelDescription.xml (FMI 3.0 co-simulation) for ``variant`` with ``guid`` (the
    instantiationToken): the variables of the FMI 2.0 description, value references by
    :func:`fmi3_vr`."""
    exposed = variables_of(variant)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<fmiModelDescription",
        '  fmiVersion="3.0"',
        f'  modelName="{variant.model_identifier}"',
        f'  instantiationToken="{guid}"',
        f'  description="{escape(variant.description)}"',
        '  generationTool="fomuav-link fmu/build.py"',
        '  variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{variant.model_identifier}"',
        '    canHandleVariableCommunicationStepSize="false"',
        '    canBeInstantiatedOnlyOncePerProcess="false"',
        '    canGetAndSetFMUState="true"',
        '    canSerializeFMUState="true"',
        '    providesDirectionalDerivative="false"',
        '    providesAdjointDerivatives="false"',
        '    hasEventMode="false"',
        '    providesIntermediateUpdate="false"',
        '    canReturnEarlyAfterIntermediateUpdate="false"/>',
    ]
    lines += _units_and_categories(variant)
    lines += ['  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>', "  <ModelVariables>"]
    lines.append(
        f'    <Float64 name="time" valueReference="{FMI3_VR_TIME}" causality="independent" '
        'variability="continuous" unit="s" description="simulated time j h"/>'
    )
    for v, name in exposed:
        attrs = [
            f'name="{escape(name)}"',
            f'valueReference="{fmi3_vr(v)}"',
            f'description="{escape(_description(v, variant))}"',
            f'causality="{v.causality}"',
        ]
        continuous = v.type == "Real" and v.causality != "parameter"
        attrs.append(
            f'variability="{"continuous" if continuous else "fixed" if v.causality == "parameter" else "discrete"}"'
        )
        if v.causality == "parameter":
            attrs.append('initial="exact"')
        elif v.causality == "output":
            attrs.append('initial="calculated"')
        attrs += _value_attributes(v, variant)
        lines.append(f"    <{FMI3_TYPE[v.type]} {' '.join(attrs)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    outputs = [fmi3_vr(v) for v, _ in exposed if v.causality == "output"]
    lines += [f'    <Output valueReference="{r}"/>' for r in outputs]
    lines += [f'    <InitialUnknown valueReference="{r}"/>' for r in outputs]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def render_model_description(variant: Variant, guid: str, source_files: tuple[str, ...]) -> str:
    """modelDescription.xml (FMI 2.0 co-simulation) for ``variant`` with ``guid``."""
    exposed = variables_of(variant)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<fmiModelDescription",
        '  fmiVersion="2.0"',
        f'  modelName="{variant.model_identifier}"',
        f'  guid="{guid}"',
        f'  description="{escape(variant.description)}"',
        '  generationTool="fomuav-link fmu/build.py"',
        '  variableNamingConvention="flat"',
        '  numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{variant.model_identifier}"',
        '    canHandleVariableCommunicationStepSize="false"',
        '    canInterpolateInputs="false"',
        '    canBeInstantiatedOnlyOncePerProcess="false"',
        '    canNotUseMemoryManagementFunctions="false"',
        '    canGetAndSetFMUstate="true"',
        '    canSerializeFMUstate="true"',
        '    providesDirectionalDerivative="false">',
        "    <SourceFiles>",
        *[f'      <File name="{f}"/>' for f in source_files],
        "    </SourceFiles>",
        "  </CoSimulation>",
    ]
    lines += _units_and_categories(variant)
    lines += [
        '  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>',
        "  <ModelVariables>",
    ]
    index_of: dict[str, int] = {}
    for idx, (v, name) in enumerate(exposed, start=1):
        index_of[v.name] = idx
        attrs = [
            f'name="{escape(name)}"',
            f'valueReference="{v.vr}"',
            f'description="{escape(_description(v, variant))}"',
            f'causality="{v.causality}"',
        ]
        if v.causality == "parameter":
            attrs += ['variability="fixed"', 'initial="exact"']
        elif v.causality == "input":
            attrs.append('variability="continuous"' if v.type == "Real" else 'variability="discrete"')
        else:  # output
            attrs += [
                'variability="continuous"' if v.type == "Real" else 'variability="discrete"',
                'initial="calculated"',
            ]
        inner = _value_attributes(v, variant)
        lines.append(f"    <!-- {idx} -->")
        lines.append(f"    <ScalarVariable {' '.join(attrs)}>")
        lines.append(f"      <{v.type} {' '.join(inner)}/>".replace(" />", "/>"))
        lines.append("    </ScalarVariable>")
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    outputs = [index_of[v.name] for v, _ in exposed if v.causality == "output"]
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)
