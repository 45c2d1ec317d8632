"""QuadrotorUAVPlant: a second plant FMU of our own, an integer-order rigid-body quadrotor.

The model is in ``quadrotor/quadrotor_cs.c`` (its header comment): the commanded
force ``u_c`` (N, NEU) goes through a simple attitude loop (the wanted thrust
axis and magnitude, a PD loop on two tilt angles, yaw 0), a first-order rotor
lag and linear drag to a rigid body integrated by RK4 at the internal step
``h``. It offers the minimal contract and nothing of the fractional plant but
``m_u``, ``g``, ``x0_*`` and ``h``: its velocity is the physical one (``vel_*``,
not the a-order ``v``, so the run derives ``D^a x``), and it has no payload
schedule, bias, disturbance, effectiveness or saturation flags; the run's
table says so. Its rotor force is ``u_x..u_z`` (the applied force).

    fomuav fmu build --variant quadrotor --out Quadrotor.fmu
    fomuav run example2 --plant fmu:Quadrotor.fmu
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape

from fomuav_link.errors import FMUError

from .variables import BASE_UNITS, Var, xml_value

__all__ = ["QUADROTOR_VARIABLES", "MODEL_IDENTIFIER", "render_quadrotor_description", "build_quadrotor"]

MODEL_IDENTIFIER = "QuadrotorUAVPlant"
SOURCE = Path(__file__).parent / "quadrotor" / "quadrotor_cs.c"


def _table() -> tuple[Var, ...]:
    rows = [(f"u_c_{a}", "input", f"commanded force, {a} axis NEU", "N", 0.0) for a in "xyz"]
    rows += [(a, "output", f"position, {a} axis NEU", "m", None) for a in "xyz"]
    rows += [(f"vel_{a}", "output", f"velocity dx/dt (physical), {a} axis NEU", "m/s", None) for a in "xyz"]
    rows += [("m_true", "output", "mass (constant: no payload schedule)", "kg", None)]
    rows += [(f"u_{a}", "output", f"rotor force T b, {a} axis NEU", "N", None) for a in "xyz"]
    rows += [
        ("tilt_x", "output", "tilt of the thrust axis towards +x", "rad", None),
        ("tilt_y", "output", "tilt of the thrust axis towards +y", "rad", None),
        ("thrust", "output", "total rotor thrust T", "N", None),
        ("m_u", "parameter", "mass", "kg", 1.5),
        ("g", "parameter", "gravity", "m/s2", 9.81),
        ("x0_x", "parameter", "initial position, x axis", "m", 0.0),
        ("x0_y", "parameter", "initial position, y axis", "m", 0.0),
        ("x0_z", "parameter", "initial position, z axis", "m", 0.0),
        ("h", "parameter", "internal step (RK4); a communication step is a whole number of h", "s", 0.001),
        ("tau_rotor", "parameter", "rotor thrust time constant", "s", 0.03),
        ("att_omega", "parameter", "attitude loop natural frequency", "rad/s", 25.0),
        ("att_zeta", "parameter", "attitude loop damping ratio", "1", 0.7),
        ("drag", "parameter", "linear drag coefficient", "N.s/m", 0.1),
        ("max_thrust", "parameter", "maximum total thrust", "N", 45.0),
        ("max_tilt", "parameter", "maximum tilt angle", "rad", 0.6),
    ]
    return tuple(Var(n, "Real", i, c, d, u, s) for i, (n, c, d, u, s) in enumerate(rows))


#: the variables, value reference = index (the enum of quadrotor_cs.c)
QUADROTOR_VARIABLES = _table()


def render_quadrotor_description(guid: str) -> str:
    """modelDescription.xml (FMI 2.0 co-simulation) of QuadrotorUAVPlant."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{guid}"',
        '  description="Integer-order rigid-body quadrotor: attitude loop, rotor lag, drag (fomuav-link)"',
        '  generationTool="fomuav-link fmu/quadrotor.py" variableNamingConvention="flat" numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="false"',
        '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false">',
        f'    <SourceFiles><File name="{SOURCE.name}"/></SourceFiles>',
        "  </CoSimulation>",
        "  <UnitDefinitions>",
    ]
    for u in sorted({v.unit for v in QUADROTOR_VARIABLES}):
        base = f"<BaseUnit {BASE_UNITS[u]}/>" if BASE_UNITS[u] else ""
        lines.append(f'    <Unit name="{escape(u)}">{base}</Unit>' if base else f'    <Unit name="{escape(u)}"/>')
    lines += [
        "  </UnitDefinitions>",
        '  <LogCategories><Category name="logStatusError"/></LogCategories>',
        '  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>',
        "  <ModelVariables>",
    ]
    for v in QUADROTOR_VARIABLES:
        kind = {"input": 'variability="continuous"', "output": 'variability="continuous" initial="calculated"'}
        attrs = kind.get(v.causality, 'variability="fixed" initial="exact"')
        start = f' start="{xml_value(v.start)}"' if v.start is not None else ""
        lines.append(
            f'    <ScalarVariable name="{v.name}" valueReference="{v.vr}" description="{escape(v.description)}" '
            f'causality="{v.causality}" {attrs}><Real unit="{escape(v.unit)}"{start}/></ScalarVariable>'
        )
    outs = [i + 1 for i, v in enumerate(QUADROTOR_VARIABLES) if v.causality == "output"]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i}"/>' for i in outs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{i}"/>' for i in outs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def build_quadrotor(out: str | Path) -> Path:
    """Compile quadrotor_cs.c (the flags of fmu/build.py) and pack QuadrotorUAVPlant.fmu at ``out``."""
    import hashlib

    from .build import CFLAGS, find_compiler, fmi_headers_dir, guid_of, platform_dir
    from .variables import Variant

    compiler = find_compiler()
    digest = hashlib.sha256(SOURCE.read_bytes() + repr((CFLAGS, compiler)).encode()).hexdigest()
    guid = guid_of(Variant(MODEL_IDENTIFIER, ""), digest)
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="fomuav-quad-") as tmp:
        so = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        cmd = [compiler, *CFLAGS, "-shared", f"-I{fmi_headers_dir()}", f'-DFOMUAV_GUID="{guid}"', str(SOURCE)]
        cmd += ["-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if proc.returncode != 0 or proc.stderr.strip():
            raise FMUError(f"compiling {SOURCE.name} failed or warned ({' '.join(cmd)}):\n{proc.stderr.strip()}")
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + f".{os.getpid()}.part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", render_quadrotor_description(guid))
            zf.write(so, f"binaries/{platform_dir()}/{MODEL_IDENTIFIER}.so")
            zf.write(SOURCE, f"sources/{SOURCE.name}")
        os.replace(partial, out)
    return out
