"""``fomuav fmu ssp SCENARIO --out system.ssp``: the plants of a scenario as an SSP 1.0 package.

The package (a zip, System Structure and Parameterization 1.0) holds::

    SystemStructure.ssd          one system "plants"
    resources/<Model>.fmu        the plant FMU (ours by default, FMI 2.0)

The system has one component per follower, ``uav<id>``, each an instance of
the same FMU with its parameters (:func:`fmu.plant.vehicle_params`: the
vehicle's fields, initial state, internal step ``h = dt / plant_substeps``
and memory) bound inline (``ssd:ParameterBindings``), and connectors for its
inputs ``u_c_x..z`` and its outputs ``x, y, z, vx, vy, vz, m_true, u_x..z,
saturated_x..z``. Nothing is connected (the controllers live outside): a
master sets the components' inputs. libcosim 0.0.6 (libcosimpy) loads and steps
it; it refuses system-level connectors wired to the components, which is why
there are none. fmpy 0.3.32 reads and schema-validates it (``read_ssd``), but its
``simulate_ssp`` needs every input connected (it fails with UnboundLocalError
otherwise) and does not apply a component's own parameter bindings, so it
cannot step this package. The communication step is the
scenario's ``dt`` (``ssd:DefaultExperiment`` and the annotation libcosim reads);
an FMU with ``canHandleVariableCommunicationStepSize="false"`` needs it exactly.
"""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from fomuav_link.scenario import Scenario

from .variables import VARIABLES, xml_value

__all__ = ["SSD_NAME", "render_ssd", "write_ssp"]

SSD_NAME = "SystemStructure.ssd"
_NS = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
)
_SSC_TYPE = {"Real": "ssc:Real", "Integer": "ssc:Integer", "Boolean": "ssc:Boolean"}
_SSV_TYPE = {"Real": "ssv:Real", "Integer": "ssv:Integer", "Boolean": "ssv:Boolean"}
_TYPE = {v.name: v.type for v in VARIABLES}
PORTS = tuple(v for v in VARIABLES if v.causality in ("input", "output"))


def render_ssd(scenario: Scenario, fmu_name: str) -> str:
    """SystemStructure.ssd of the plants of ``scenario`` (module docstring), the FMU at
    ``resources/<fmu_name>``."""
    from .plant import vehicle_params

    dt = float(scenario.clock.dt)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(scenario.name)}',
        '  generationTool="fomuav-link fmu/ssp.py">',
        f'  <ssd:System name="plants" description={quoteattr(f"the followers of {scenario.name}, one FMU each")}>',
        "    <ssd:Connectors>",
    ]
    inputs = [v for v in PORTS if v.causality == "input"]
    for vid in scenario.follower_ids:  # the system's inputs: each vehicle's commanded force
        for v in inputs:
            lines.append(
                f'      <ssd:Connector name="uav{vid}_{v.name}" kind="input"><ssc:Real unit="N"/></ssd:Connector>'
            )
    lines += ["    </ssd:Connectors>", "    <ssd:Elements>"]
    for vid in scenario.follower_ids:
        lines.append(
            f'      <ssd:Component name="uav{vid}" type="application/x-fmu-sharedlibrary" '
            f'source="resources/{escape(fmu_name)}">'
        )
        lines.append("        <ssd:Connectors>")
        for v in PORTS:
            unit = f' unit="{escape(v.unit)}"' if v.unit and v.type == "Real" else ""
            lines.append(
                f'          <ssd:Connector name="{v.name}" kind="{v.causality}"><{_SSC_TYPE[v.type]}{unit}/></ssd:Connector>'
            )
        lines += [
            "        </ssd:Connectors>",
            "        <ssd:ParameterBindings>",
            "          <ssd:ParameterBinding>",
            "            <ssd:ParameterValues>",
            f'              <ssv:ParameterSet version="1.0" name="uav{vid}">',
            "                <ssv:Parameters>",
        ]
        for name, value in vehicle_params(scenario, vid).items():
            t = _SSV_TYPE[_TYPE[name]]
            lines.append(
                f'                  <ssv:Parameter name="{name}"><{t} value="{xml_value(value)}"/></ssv:Parameter>'
            )
        lines += [
            "                </ssv:Parameters>",
            "              </ssv:ParameterSet>",
            "            </ssd:ParameterValues>",
            "          </ssd:ParameterBinding>",
            "        </ssd:ParameterBindings>",
            "      </ssd:Component>",
        ]
    lines += [
        "    </ssd:Elements>",
        "  </ssd:System>",
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{xml_value(float(scenario.clock.duration))}">',
        "    <ssd:Annotations>",
        '      <ssc:Annotation type="com.opensimulationplatform">',
        "        <osp:Algorithm>",
        f'          <osp:FixedStepAlgorithm baseStepSize="{xml_value(dt)}"/>',
        "        </osp:Algorithm>",
        "      </ssc:Annotation>",
        "    </ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        "",
    ]
    return "\n".join(lines)


def write_ssp(scenario: Scenario, out: str | Path, fmu: str | Path | None = None) -> Path:
    """Write the SSP package of ``scenario``'s plants to ``out`` (a .ssp zip) with ``fmu``
    (default: our FractionalUAVPlant, built on first use). Returns ``out``."""
    from .contract import read_plant_fmu

    if fmu is None:
        from .build import cached_fmu

        fmu = cached_fmu("fractional")
    fmu = Path(fmu)
    md = read_plant_fmu(fmu)  # BadFMUError for an unusable FMU
    name = f"{md.coSimulation.modelIdentifier}.fmu"
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + f".{os.getpid()}.part")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_NAME, render_ssd(scenario, name))
        with open(fmu, "rb") as src, zf.open(f"resources/{name}", "w") as dst:
            shutil.copyfileobj(src, dst)
    os.replace(partial, out)
    return out
