"""``fomuav controller``: run one follower controller process (see controllers/follower.py).

    fomuav controller --id I --scenario FILE [--out DIR] [--zenoh-config FILE]
    fomuav controller --id I,J,K ...      # several followers in one process (lockstep)

Exit status: 0 completed, 1 failed (message on stderr), 130 stopped by SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import sys

from fomuav_link.errors import ConfigError
from fomuav_link.transport.signing import parse_key_hex, read_key_file

from .follower import Follower
from .process import (
    StopRequested,
    add_process_arguments,
    install_stop_handlers,
    load_process_scenario,
    open_uav_bus,
    set_batch_scheduling,
)
from .vehicle_client import SIGNALS_EVERY, VehicleClient

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_process_arguments(parser, "follower", many=True)
    parser.add_argument(
        "--signals-every",
        type=int,
        default=SIGNALS_EVERY,
        help="send s, e, ev, nn, u_c, m_hat to the vehicle (its .tlog) every N steps; 0 never "
        f"(default {SIGNALS_EVERY}; every step is in controller_<i>.npz)",
    )
    parser.add_argument(
        "--profile",
        default=None,
        help="write a cProfile of the run to this file; {id} is replaced by the id (benchmarks)",
    )
    parser.add_argument(
        "--signing-key-file",
        default=None,
        help="MAVLink 2 signing key (64 hex digits) in this file (default scenario.sitl.signing_key)",
    )
    parser.add_argument(
        "--step-timeout",
        type=float,
        default=30.0,
        help="wall s a lockstep wait may take before the process gives up (default 30)",
    )


def main(args) -> int:
    install_stop_handlers()
    if not args.no_sched_batch:
        set_batch_scheduling()
    sc, out = load_process_scenario(args)
    from fomuav_link.network import Topology

    ids = args.id
    bad = [i for i in ids if i not in sc.follower_ids]
    if bad:
        raise ConfigError(f"--id: {bad} not a follower of scenario {sc.name} (followers {list(sc.follower_ids)})")
    if len(ids) > 1 and sc.clock.mode != "lockstep":
        raise ConfigError("--id: several followers a process need clock.mode = 'lockstep'")
    if args.signing_key_file:
        key = read_key_file(args.signing_key_file)
    else:
        key = parse_key_hex(sc.sitl.signing_key, "sitl.signing_key") if sc.sitl.signing_key else None
    links = []
    for i in ids:
        veh = sc.vehicle_of(i)
        links.append(
            VehicleClient(
                i,
                (sc.sitl.host, sc.sitl.base_port + i),
                sc.clock.dt,
                sc.controller.setpoint,
                veh.m_u,
                sc.model.g,
                veh.max_thrust,
                signing_key=key,
            )
        )
    topo = Topology.from_scenario(sc)
    label = ",".join(str(i) for i in ids)
    try:
        with open_uav_bus(sc, topo, ids if len(ids) > 1 else ids[0], args.zenoh_config, args.lease_ms) as bus:
            follower = Follower(
                sc,
                ids if len(ids) > 1 else ids[0],
                bus,
                links if len(ids) > 1 else links[0],
                out,
                hold_lost=sc.run.on_process_loss == "continue",
                start_timeout=sc.run.start_timeout,
                step_timeout=args.step_timeout,
                signals_every=args.signals_every,
            )
            if args.profile:
                import cProfile

                prof = cProfile.Profile()
                try:
                    stats = prof.runcall(follower.run)
                finally:
                    prof.dump_stats(args.profile.format(id=label))
            else:
                stats = follower.run()
    except StopRequested as exc:
        print(f"fomuav controller {label}: stopped by {exc}", file=sys.stderr)
        return 130
    print(
        f"fomuav controller {label}: {stats.status} at step {stats.steps_done}; "
        f"wait vehicle {stats.wait_vehicle_s:.2f} s, neighbours {stats.wait_neighbours_s:.2f} s, "
        f"compute {stats.compute_s:.2f} s; callback errors {stats.callback_errors} {stats.message}",
        flush=True,
    )
    return 0 if stats.status == "completed" else (130 if stats.status == "interrupted" else 1)
