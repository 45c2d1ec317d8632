"""``fomuav fmu``: build, locate, inspect and validate the plant FMU.

    fomuav fmu build [--out PATH] [--variant fractional|integer|ned|quadrotor] [--fmi 2|3]
    fomuav fmu path  [--variant ...] [--fmi 2|3]   the cached FMU (built on first use)
    fomuav fmu info PATH                      model identifier, guid, ports, parameters
    fomuav fmu validate PATH                  fmpy's validation; exit 1 on any problem
    fomuav fmu map-template PATH [--out FILE] a starter mapping for another plant FMU (fmu/template.py)
    fomuav fmu ssp SCENARIO --out X.ssp [--fmu PATH]   the scenario's plants as an SSP 1.0 package

A variant with other port names (``integer``) also gets ``<stem>.map.toml``
beside it, the mapping FMUPlant reads by default (so ``fomuav sitl --plant
fmu:PATH`` drives it unchanged). Without ``--out`` the FMU goes to the cache (``$FOMUAV_CACHE`` or
``~/.cache/fomuav-link``) keyed by a hash of the sources; the path is printed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fomuav_link.errors import ConfigError

from .variables import VARIANTS

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="fmu_command", metavar="ACTION")
    b = sub.add_parser("build", help="compile the C sources and pack the .fmu")
    b.add_argument("--out", type=Path, default=None, help="where to write the .fmu (default: the cache)")
    b.add_argument(
        "--variant",
        choices=sorted(VARIANTS) + ["quadrotor"],
        default="fractional",
        help="which FMU (default fractional; quadrotor: the rigid-body plant of fmu/quadrotor.py)",
    )
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2.0; 3 for FMI 3.0)")
    p = sub.add_parser("path", help="print the cached FMU's path (building it on first use)")
    p.add_argument("--variant", choices=sorted(VARIANTS), default="fractional")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    i = sub.add_parser("info", help="describe an FMU: identifier, guid, ports, parameters")
    i.add_argument("path", type=Path)
    v = sub.add_parser("validate", help="validate an FMU with fmpy (0 problems expected)")
    v.add_argument("path", type=Path)
    t = sub.add_parser("map-template", help="print a starter mapping (--fmu-map FILE) for another plant FMU")
    t.add_argument("path", type=Path)
    t.add_argument("--out", type=Path, default=None, help="write it here instead of printing it")
    s = sub.add_parser("ssp", help="write the plants of a scenario as an SSP 1.0 package (fmu/ssp.py)")
    s.add_argument("scenario", help="scenario TOML file or built-in name")
    s.add_argument("--out", type=Path, required=True, help="the .ssp file to write")
    s.add_argument("--fmu", type=Path, default=None, help="the plant FMU (default: ours, built on first use)")


def _info(path: Path) -> int:
    import fmpy

    if not path.is_file():
        raise ConfigError(f"path: no such FMU: {path}")
    md = fmpy.read_model_description(str(path))
    cs = md.coSimulation
    print(f"{path}")
    print(f"  FMI {md.fmiVersion}, model {md.modelName!r}, guid {md.guid}")
    if cs is not None:
        print(
            f"  co-simulation: modelIdentifier {cs.modelIdentifier}, canGetAndSetFMUstate {cs.canGetAndSetFMUstate}, "
            f"canSerializeFMUstate {cs.canSerializeFMUstate}, "
            f"canHandleVariableCommunicationStepSize {cs.canHandleVariableCommunicationStepSize}"
        )
    for causality in ("input", "output", "parameter"):
        vs = [v for v in md.modelVariables if v.causality == causality]
        print(f"  {causality}s ({len(vs)}):")
        for v in vs:
            unit = f" [{v.unit}]" if v.unit else ""
            start = f" = {v.start}" if v.start is not None else ""
            print(f"    {v.name}: {v.type}{unit}{start}  (vr {v.valueReference})")
    return 0


def _validate(path: Path) -> int:
    from fmpy.validation import validate_fmu

    if not path.is_file():
        raise ConfigError(f"path: no such FMU: {path}")
    problems = validate_fmu(str(path))
    for p in problems:
        print(f"problem: {p}")
    print(f"{path}: {len(problems)} problem(s)")
    return 1 if problems else 0


def main(args: argparse.Namespace) -> int:
    from .build import build_fmu, cached_fmu
    from .mapping import render_mapping, variant_mapping
    from .plant import sidecar_mapping_path

    cmd = getattr(args, "fmu_command", None)
    if cmd == "build" and args.variant == "quadrotor":
        from .quadrotor import MODEL_IDENTIFIER, build_quadrotor

        if args.fmi != 2:
            raise ConfigError("--fmi: the quadrotor FMU is FMI 2.0 only")
        print(build_quadrotor(args.out or Path(f"{MODEL_IDENTIFIER}.fmu")))
        return 0
    if cmd == "build":
        out = (
            build_fmu(args.out, args.variant, args.fmi) if args.out is not None else cached_fmu(args.variant, args.fmi)
        )
        print(out)
        mapping = variant_mapping(args.variant)
        if mapping:  # other port names: write the sidecar mapping FMUPlant picks up
            side = sidecar_mapping_path(out)
            side.write_text(render_mapping(mapping, f"our name -> {VARIANTS[args.variant].model_identifier} name"))
            print(side)
        return 0
    if cmd == "path":
        print(cached_fmu(args.variant, args.fmi))
        return 0
    if cmd == "info":
        return _info(args.path)
    if cmd == "validate":
        return _validate(args.path)
    if cmd == "map-template":
        from .template import render_template

        text = render_template(args.path)
        if args.out is None:
            print(text, end="")
        else:
            args.out.write_text(text)
            print(args.out)
        return 0
    if cmd == "ssp":
        from fomuav_link.scenario import load_scenario

        from .ssp import write_ssp

        print(write_ssp(load_scenario(args.scenario), args.out, args.fmu))
        return 0
    raise ConfigError("fmu: give an action: build, path, info, validate, map-template or ssp (see fomuav fmu --help)")
