"""The ``fomuav`` command line: one subcommand per module, loaded lazily.

Each subcommand lives in its own module that provides ``add_arguments(parser)``
and ``main(args) -> int``; this file only lists them. Exit codes: 0 success,
1 a run that failed (message names what failed), 2 bad input (argparse errors,
bad scenario files), 130 interrupted, 74 (EX_IOERR) a process that could not
write its output (full disk, read-only file system; ``fomuav run`` itself then
exits 1 with status ``io_error``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import __version__
from .errors import ConfigError, FomuavError, TopologyError
from .transport.safe_io import EX_IOERR, is_output_failure

# name -> (module, one-line help). Modules are imported only when used, so a
# slow import (fmpy, zenoh) never delays `fomuav --version`.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("fomuav_link._cli_sim", "run the in-process reference simulator"),
    "compare": ("fomuav_link._cli_compare", "run every controller on one scenario and tabulate"),
    "sweep": ("fomuav_link._cli_sweep", "run the simulator over a grid of scenario settings (in parallel)"),
    "sitl": ("fomuav_link.sitl.cli", "run SITL vehicles that speak MAVLink 2"),
    "fmu": ("fomuav_link.fmu.cli", "build or inspect the plant FMU"),
    "controller": ("fomuav_link.controllers.follower_cli", "run one follower controller process"),
    "leader": ("fomuav_link.controllers.leader_cli", "run one leader process"),
    "run": ("fomuav_link.launch.run_cli", "run the distributed co-simulation (main job)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fomuav",
        description="Fractional-order UAV swarm containment: SITL, MAVLink, zenoh and FMU co-simulation.",
    )
    parser.add_argument("--version", action="version", version=f"fomuav-link {__version__}")
    parser.add_argument(
        "--parent-pid",
        type=int,
        default=None,
        help="end this process (SIGTERM) when its parent, process PID, dies (`fomuav run` sets it for its children)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module_name)
        if name in _wanted(sys.argv):
            _load(module_name).add_arguments(p)
    return parser


def _wanted(argv: list[str]) -> set[str]:
    # Only the chosen subcommand's module is imported to add its arguments.
    return {a for a in argv[1:] if a in SUBCOMMANDS}


def _load(module_name: str):
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise SystemExit(f"fomuav: subcommand module {module_name} is not available in this build") from None
        raise


def main(argv: list[str] | None = None) -> int:
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    parser = build_parser()
    args = parser.parse_args()
    if not getattr(args, "_module", None):
        parser.print_help()
        return 2
    if args.parent_pid is not None:
        from .launch.orphans import die_with_parent

        die_with_parent(args.parent_pid)
    module = _load(args._module)
    try:
        return int(module.main(args) or 0)
    except (ConfigError, TopologyError) as exc:  # bad input
        print(f"fomuav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if not is_output_failure(exc):
            raise
        return _output_failure(args.command, exc)
    except FomuavError as exc:
        print(f"fomuav {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"fomuav {args.command}: interrupted", file=sys.stderr)
        return 130


def _output_failure(command: str, exc: OSError) -> int:
    """One line (if it can still be written at all), then EX_IOERR -- or 1 for ``fomuav run``,
    whose status ``io_error`` is a failed run; stdout/stderr are swapped for /dev/null so that
    the interpreter's last flush onto a full disk cannot fail again."""
    try:
        print(f"fomuav {command}: io_error: {exc}", file=sys.stderr, flush=True)
    except OSError:
        pass
    sys.stdout = sys.stderr = open(os.devnull, "w")
    return 1 if command == "run" else EX_IOERR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
