"""``fomuav sitl``: run SITL vehicles that speak MAVLink 2 (one process, one or several vehicles).

Examples::

    fomuav sitl --id 0 --clock realtime           # as PX4 SITL: MAVSDK udpin://0.0.0.0:14540,
                                                  # QGroundControl / MAVProxy on 14550
    fomuav sitl --ids 0-9 --port 14540            # bind mode: vehicle i listens on 14540 + i
    fomuav sitl --id 3 --out udp:127.0.0.1:14600  # one vehicle, telemetry pushed to a listener
    fomuav sitl --ids 0,1 --clock realtime --signing-key 00ff...  (64 hex digits)

Order of precedence: the scenario file, then the flags. Exit 0 on SIGINT/SIGTERM (logs
written), 1 if the plant diverged, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

from fomuav_link._cli_sim import add_fmu_arguments
from fomuav_link.errors import ConfigError
from fomuav_link.kinds import CLOCK_KINDS, PORTS_KINDS, START_KINDS
from fomuav_link.scenario import load_scenario
from fomuav_link.timebase import whole_ratio
from fomuav_link.transport.mavlink_endpoint import parse_udp_url
from fomuav_link.transport.signing import parse_key_hex, read_key_file

from .emulator import Emulator, EmulatorConfig, ExitStatus
from .plants import make_plant, parse_plant_spec

__all__ = ["add_arguments", "main", "parse_ids", "UNBOUNDED_HORIZON_S"]

#: SOE horizon of a vehicle that runs until stopped, s: a day (~75 exponentials, SPEC 7).
UNBOUNDED_HORIZON_S = 86400.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the flags of ``fomuav sitl``."""
    who = parser.add_mutually_exclusive_group(required=True)
    who.add_argument("--id", type=int, help="host this one vehicle (global follower id)")
    who.add_argument("--ids", help="host these vehicles: '0-11', '0,2,5' or 'all' (every follower)")
    parser.add_argument("--scenario", default=None, help="scenario TOML file or built-in name (default example2)")
    parser.add_argument("--host", default=None, help="address to bind (default scenario.sitl.host)")
    parser.add_argument(
        "--ports",
        choices=PORTS_KINDS,
        default=None,
        help="px4: send to 14540+i / 14550 from 14580+i, as PX4 SITL; bind: listen on --port+i (default scenario.sitl.ports)",
    )
    parser.add_argument(
        "--port", type=int, default=None, help="bind mode's base UDP port: vehicle i on PORT+i (implies --ports bind)"
    )
    parser.add_argument("--remote-host", default=None, help="px4 mode: where the API/GCS links go (default 127.0.0.1)")
    parser.add_argument("--api-port", type=int, default=None, help="px4 mode: vehicle i sends to API_PORT+i (14540)")
    parser.add_argument("--local-port", type=int, default=None, help="px4 mode: vehicle i binds LOCAL_PORT+i (14580)")
    parser.add_argument("--gcs-port", type=int, default=None, help="px4 mode: the GCS link's port (14550)")
    parser.add_argument("--no-gcs", action="store_true", help="px4 mode: no GCS link")
    parser.add_argument(
        "--start",
        choices=START_KINDS[1:],
        default=None,
        help="time starts at boot (PX4) or once every vehicle is armed (default: armed in lockstep, boot in real time)",
    )
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds to run (default: see --steps)")
    parser.add_argument("--clock", choices=CLOCK_KINDS, default=None, help="default scenario.clock.mode")
    parser.add_argument(
        "--plant",
        default="python",
        help="'python' (default), 'fmu' (the project's plant FMU) or 'fmu:PATH' (any FMU with the plant's ports)",
    )
    add_fmu_arguments(parser)
    parser.add_argument(
        "--log-dir", default="sitl_logs", help="where .tlog, .npz and summaries go (default ./sitl_logs)"
    )
    parser.add_argument(
        "--signing-key", default=None, help="MAVLink 2 signing key, 64 hex digits (default scenario.sitl.signing_key)"
    )
    parser.add_argument(
        "--signing-key-file",
        default=None,
        help="read the signing key (64 hex digits) from this file (what `fomuav run` passes; wins over --signing-key)",
    )
    parser.add_argument(
        "--out",
        action="append",
        default=[],
        metavar="udp:HOST:PORT",
        help="also send telemetry here unprompted (repeatable)",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="control steps to run, 0 = until SIGINT/SIGTERM (default: the scenario's duration in lockstep, "
        "until stopped in real time)",
    )


def parse_ids(text: str, follower_ids: tuple[int, ...]) -> tuple[int, ...]:
    """'0-3,7' -> (0, 1, 2, 3, 7); 'all' -> every follower; ConfigError names --ids."""
    if text.strip() == "all":
        return tuple(follower_ids)
    ids: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                if int(b) < int(a):
                    raise ConfigError(f"--ids: a range must go upwards, got {part!r}")
                ids.extend(range(int(a), int(b) + 1))
            else:
                ids.append(int(part))
    except ValueError:
        raise ConfigError(f"--ids: expected a list like '0-11' or '0,2,5', got {text!r}") from None
    if len(set(ids)) != len(ids):
        raise ConfigError(f"--ids: duplicate ids in {text!r}")
    unknown = [i for i in ids if i not in follower_ids]
    if unknown:
        raise ConfigError(f"--ids: {unknown} are not follower ids of the scenario (followers: {list(follower_ids)})")
    return tuple(ids)


def _signing_key(args: argparse.Namespace, scenario_key: str) -> bytes | None:
    """The key: ``--signing-key-file``, else ``--signing-key``, else ``sitl.signing_key`` (or none)."""
    if args.signing_key_file:
        return read_key_file(args.signing_key_file)
    if args.signing_key is not None:
        return parse_key_hex(args.signing_key, "--signing-key") if args.signing_key else None
    return parse_key_hex(scenario_key, "sitl.signing_key") if scenario_key else None


def build_config(args: argparse.Namespace) -> tuple[EmulatorConfig, str]:
    """The emulator configuration and plant spec from parsed arguments."""
    sc = load_scenario(args.scenario)
    ids = (args.id,) if args.id is not None else parse_ids(args.ids, sc.follower_ids)
    if args.id is not None and args.id not in sc.follower_ids:
        raise ConfigError(f"--id: {args.id} is not a follower id of the scenario (followers: {list(sc.follower_ids)})")
    parse_plant_spec(args.plant)
    key = _signing_key(args, sc.sitl.signing_key)
    outs = tuple(parse_udp_url(u) for u in (*sc.sitl.out, *args.out))
    if args.steps is not None and args.steps < 0:
        raise ConfigError(f"--steps: must be >= 0 (0: until stopped), got {args.steps}")
    clock = args.clock or sc.clock.mode
    ports = "bind" if args.port is not None else (args.ports or sc.sitl.ports)
    # PX4's ports in real time: a PX4-like vehicle (time from boot, until stopped); lockstep or
    # bind mode: a co-simulation vehicle (time from arming, the scenario's duration)
    px4_like = clock == "realtime" and ports == "px4"
    start = args.start or (sc.sitl.start if sc.sitl.start != "auto" else ("boot" if px4_like else "armed"))
    if args.duration is not None:
        if not (args.duration > 0 and whole_ratio(args.duration, sc.clock.dt) is not None):
            raise ConfigError(
                f"--duration: must be > 0 and a whole number of steps of {sc.clock.dt} s, got {args.duration}"
            )
        steps = whole_ratio(args.duration, sc.clock.dt)
    elif args.steps is not None:
        steps = args.steps
    else:
        steps = 0 if px4_like else sc.clock.steps
    if steps == 0 and sc.numerics.soe_horizon == 0:
        # no end: the plant's SOE kernel must stay accurate beyond the scenario's duration
        sc = replace(sc, numerics=replace(sc.numerics, soe_horizon=UNBOUNDED_HORIZON_S))
    cfg = EmulatorConfig(
        scenario=sc,
        vehicle_ids=ids,
        log_dir=Path(args.log_dir),
        host=args.host or (sc.sitl.host if ports == "bind" else "0.0.0.0"),
        base_port=args.port if args.port is not None else sc.sitl.base_port,
        clock=clock,
        steps=steps,
        outs=outs,
        signing_key=key,
        ports=ports,
        remote_host=args.remote_host or sc.sitl.remote_host,
        api_port=args.api_port if args.api_port is not None else sc.sitl.api_port,
        local_port=args.local_port if args.local_port is not None else sc.sitl.local_port,
        gcs=sc.sitl.gcs and not args.no_gcs,
        gcs_port=args.gcs_port if args.gcs_port is not None else sc.sitl.gcs_port,
        start=start,
    )
    cfg.check()
    return cfg, args.plant


def main(args: argparse.Namespace) -> int:
    """Run the emulator until SIGINT/SIGTERM."""
    cfg, plant_spec = build_config(args)
    plant = make_plant(plant_spec, cfg.scenario, cfg.vehicle_ids, args.fmu_map, args.strict)
    contract = getattr(plant, "contract", None)  # a plant FMU: what it lacks, once, at start
    if contract is not None:
        if args.strict:
            contract.check_strict()
        print(contract.text(), file=sys.stderr, flush=True)
    emu = Emulator(cfg, plant)
    where = "; ".join(
        f"{i}: udp {cfg.bind_of(i)[0]}:{cfg.bind_of(i)[1]}"
        + (" -> " + ", ".join(f"{h}:{p}" for h, p in cfg.remotes_of(i)) if cfg.remotes_of(i) else "")
        for i in cfg.vehicle_ids
    )
    length = f"{cfg.steps} steps" if cfg.steps else "until stopped"
    print(
        f"fomuav sitl: vehicles {where}; clock {cfg.clock}, start at {cfg.start}, {length}",
        file=sys.stderr,
        flush=True,
    )
    prof_path = os.environ.get("FOMUAV_SITL_PROFILE")  # benchmarks: cProfile of the emulator
    if prof_path:
        import cProfile

        prof = cProfile.Profile()
        try:
            result = prof.runcall(emu.run)
        finally:
            prof.dump_stats(prof_path.format(pid=os.getpid()))
    else:
        result = emu.run()
    if result.status is ExitStatus.IO_ERROR:
        raise result.error  # OutputError: the CLI prints it in one line and exits EX_IOERR (74)
    print(
        f"fomuav sitl: {result.status.value} after {result.steps_done} steps; logs in {cfg.log_dir}",
        file=sys.stderr,
        flush=True,
    )
    if result.status in (ExitStatus.DIVERGED, ExitStatus.FAILED):
        print(f"fomuav sitl: failed: {result.message}", file=sys.stderr)
        return 1
    return 0
