"""``fomuav sim``: run the in-process reference simulator and write a run directory.

    fomuav sim [SCENARIO] [--controller ftag|published|baseline] [--duration S] [--dt S]
               [--out DIR] [--plant python|fmu[:PATH]] [--wire none|mavlink]
               [--switching sign|boundary] [--memory soe|full] [--no-plots] [--no-csv]

SCENARIO is a TOML file or a built-in name (default ``example2``); flags
override the file (scenario.apply_overrides). Exit codes: 0 completed,
1 the run ended otherwise (diverged, interrupted; the run directory is still
written), 2 bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

from .kinds import CONTROLLER_KINDS, MEMORY_KINDS, SWITCHING_KINDS, WIRE_KINDS
from .progress import Progress
from .results import RunStatus
from .scenario import Scenario, apply_overrides, load_scenario

__all__ = ["add_arguments", "main", "add_scenario_arguments", "resolve_scenario", "open_plant"]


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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, help="controller variant (default: the scenario's)")
    parser.add_argument("--plant", default="python", help="python (default) or fmu[:PATH] (fmu.plant.FMUPlant)")
    parser.add_argument("--wire", choices=WIRE_KINDS, default="none", help="apply MAVLink float32 rounding")


def resolve_scenario(args: argparse.Namespace, controller: str | None = None) -> Scenario:
    """Load the scenario and apply the flags (file first, then flags)."""
    return apply_overrides(
        load_scenario(args.scenario),
        controller=controller,
        duration=args.duration,
        dt=args.dt,
        switching=args.switching,
        memory=args.memory,
    )


def default_out(command: str, scenario: Scenario, suffix: str = "") -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{command}-{scenario.name}{suffix}-{stamp}"


@contextlib.contextmanager
def open_plant(spec: str, scenario: Scenario):
    """The plant named by ``--plant`` (``fomuav_link.sitl.plants``, the one parser): None for the
    simulator's own Python plant, else the plant, closed at exit."""
    # the command line is the application layer: it may reach the plant drivers
    from .sitl.plants import make_plant, parse_plant_spec

    ps = parse_plant_spec(spec)
    if ps.kind == "python":
        yield None
        return
    plant = make_plant(ps, scenario)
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
    with open_plant(args.plant, scenario) as plant:
        progress.stepping(scenario.clock.steps)
        result = simulate(scenario, plant=plant, wire=args.wire, progress=progress)
    progress.close()
    result.info["plant"] = args.plant if args.plant != "python" else "FractionalPlant"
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
