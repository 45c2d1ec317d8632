"""``fomuav sim``: run the in-process reference simulator and write a run directory.

    fomuav sim [SCENARIO] [--controller ftag|published|baseline] [--duration S] [--dt S]
               [--out DIR] [--plant python|fmu[:PATH]] [--fmu-map FILE] [--strict] [--wire none|mavlink]
               [--switching sign|boundary] [--memory soe|full] [--set PATH=VALUE ...]
               [--no-plots] [--no-csv]

SCENARIO is a TOML file or a built-in name (default ``example2``); flags
override the file (scenario.apply_overrides), then each ``--set PATH=VALUE`` in order
(any scenario field, e.g. ``--set controller.k1=4``; sweep.py). With a plant FMU, what it lacks
of the contract (fmu/contract.py) is printed once at start and written to the
run directory (plant_contract.md, report.md); ``--strict`` refuses such an FMU.
Exit codes: 0 completed,
1 the run ended otherwise (diverged, interrupted; the run directory is still
written), 2 bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

from .errors import ConfigError
from .kinds import CONTROLLER_KINDS, MEMORY_KINDS, SWITCHING_KINDS, WIRE_KINDS
from .progress import Progress
from .results import RunStatus
from .scenario import Scenario, apply_overrides, load_scenario

__all__ = ["add_arguments", "main", "add_scenario_arguments", "add_fmu_arguments", "resolve_scenario", "open_plant"]


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The scenario and override flags shared by ``sim`` and ``compare``."""
    parser.add_argument(
        "scenario", nargs="?", default="example2", help="scenario TOML file or built-in name (default: example2)"
    )
    parser.add_argument("--duration", type=float, help="simulated time, s")
    parser.add_argument("--dt", type=float, help="control step, s")
    parser.add_argument("--switching", choices=SWITCHING_KINDS, help="switching term of the sliding mode")
    parser.add_argument("--memory", choices=MEMORY_KINDS, help="fractional memory")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/<command>-<scenario>-<time>)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--no-csv", action="store_true", help="skip timeseries.csv (the npz is always written)")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress (phases and stepping progress on stderr otherwise)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="set a scenario field after the file and the flags, e.g. controller.k1=4 or network.delay=0.05 "
        "(repeatable, applied in order)",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, help="controller variant (default: the scenario's)")
    parser.add_argument("--plant", default="python", help="python (default) or fmu[:PATH] (fmu.plant.FMUPlant)")
    add_fmu_arguments(parser)
    parser.add_argument("--wire", choices=WIRE_KINDS, default="none", help="apply MAVLink float32 rounding")


def add_fmu_arguments(parser: argparse.ArgumentParser) -> None:
    """``--fmu-map`` and ``--strict``: how a plant FMU is matched (``sim``, ``sitl``, ``run``)."""
    parser.add_argument(
        "--fmu-map",
        type=Path,
        default=None,
        metavar="FILE",
        help="plant FMU mapping file (our name -> its variable, sign/scale; see `fomuav fmu map-template`); "
        "default: the scenario's [plant.fmu.map], else <fmu stem>.map.toml beside the FMU",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="refuse a plant FMU that lacks any feature of the contract (exit 2) instead of running without it",
    )


def resolve_scenario(args: argparse.Namespace, controller: str | None = None) -> Scenario:
    """Load the scenario and apply the flags (file first, then flags, then ``--set`` in order)."""
    from .sweep import apply_settings, parse_setting

    sc = apply_overrides(
        load_scenario(args.scenario),
        controller=controller,
        duration=args.duration,
        dt=args.dt,
        switching=args.switching,
        memory=args.memory,
    )
    return apply_settings(sc, [parse_setting(s) for s in getattr(args, "set", [])])


def default_out(command: str, scenario: Scenario, suffix: str = "") -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{command}-{scenario.name}{suffix}-{stamp}"


@contextlib.contextmanager
def open_plant(spec: str, scenario: Scenario, fmu_map: Path | None = None, strict: bool = False):
    """The plant named by ``--plant`` (``fomuav_link.sitl.plants``, the one parser): None for the
    simulator's own Python plant, else the plant, closed at exit. ``fmu_map`` / ``strict``: the
    FMU plant's ``mapping`` / ``strict`` (ConfigError with the python plant)."""
    # the command line is the application layer: it may reach the plant drivers
    from .sitl.plants import make_plant, parse_plant_spec

    ps = parse_plant_spec(spec)
    if ps.kind == "python":
        if fmu_map is not None or strict:
            raise ConfigError("--fmu-map / --strict: only with --plant fmu[:PATH]")
        yield None
        return
    plant = make_plant(ps, scenario, fmu_map=fmu_map, strict=strict)
    try:
        yield plant
    finally:
        close = getattr(plant, "close", None)
        if close is not None:
            close()


def main(args: argparse.Namespace) -> int:
    from .report import summary_lines, write_run_directory
    from .sim import simulate

    scenario = resolve_scenario(args, controller=args.controller)
    out = args.out or default_out("sim", scenario, f"-{scenario.controller.kind}")
    progress = Progress(f"{scenario.name}/{scenario.controller.kind}", scenario.clock.dt, quiet=args.quiet)
    if args.plant != "python":
        progress.phase(f"loading the plant FMU ({args.plant})")
    with open_plant(args.plant, scenario, args.fmu_map, args.strict) as plant:
        contract = getattr(plant, "contract", None)  # a plant FMU: BadFMUError (exit 2) before anything runs
        if contract is not None:
            if args.strict:
                contract.check_strict()
            print(contract.text(), file=sys.stderr, flush=True)  # once, at start
        progress.stepping(scenario.clock.steps)
        result = simulate(scenario, plant=plant, wire=args.wire, progress=progress)
    progress.close()
    result.info["plant"] = args.plant if args.plant != "python" else "FractionalPlant"
    if contract is not None:
        result.info["plant_contract"] = contract.to_dict()
    metrics, _ = write_run_directory(result, out, plots=not args.no_plots, csv=not args.no_csv, phase=progress.phase)
    print(
        f"{scenario.name} / {scenario.controller.kind}: {result.status.value} after {result.t[-1]:.2f} s simulated "
        f"({result.info['wall_time_s']:.1f} s wall, {result.info['real_time_factor']:.1f}x real time)"
    )
    if result.message:
        print(f"  {result.message}")
    for line in summary_lines(metrics):
        print(f"  {line}")
    print(f"  run directory: {out}")
    return 0 if result.status is RunStatus.COMPLETED else 1
