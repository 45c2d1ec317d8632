"""``fomuav leader``: run one leader process (see controllers/leader.py).

    fomuav leader --id K --scenario FILE [--out DIR] [--zenoh-config FILE] [--log-dir DIR] [--port BASE]

The leader is also a kinematic MAVLink vehicle (system id K + 1) listening on udp
``--host``:``--port`` + K (default every interface, 0.0.0.0 -- a leader may run on another host
than the vehicles -- and scenario.sitl.base_port), its tlog in ``--log-dir`` (default ``--out``);
``--no-mavlink`` turns that off.

Exit status: 0 completed, 1 failed, 130 stopped by SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import ExitStack
from pathlib import Path

from fomuav_link.errors import ConfigError

from .leader import LeaderProcess
from .process import (
    StopRequested,
    add_process_arguments,
    install_stop_handlers,
    load_process_scenario,
    open_uav_bus,
    set_batch_scheduling,
)

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_process_arguments(parser, "leader")
    parser.add_argument(
        "--linger",
        type=float,
        default=0.5,
        help="s to keep the session open after the last batch so it reaches everyone (default 0.5)",
    )
    parser.add_argument("--log-dir", default=None, help="where vehicle_<id>.tlog goes (default: --out)")
    parser.add_argument("--host", default="0.0.0.0", help="the leader vehicle's bind address (default 0.0.0.0)")
    parser.add_argument("--port", type=int, default=None, help="bind base port: the leader on PORT + id")
    parser.add_argument("--no-mavlink", action="store_true", help="no MAVLink vehicle for this leader")


def main(args) -> int:
    install_stop_handlers()
    if not args.no_sched_batch:
        set_batch_scheduling()
    sc, out = load_process_scenario(args)
    from fomuav_link.network import Topology

    if args.id not in sc.leader_ids:
        raise ConfigError(f"--id: {args.id} is not a leader of scenario {sc.name} (leaders {list(sc.leader_ids)})")
    topo = Topology.from_scenario(sc)
    vehicle = None
    if not args.no_mavlink:
        from fomuav_link.sitl.kinematic import KinematicVehicle

        base = args.port if args.port is not None else sc.sitl.base_port
        bind = (args.host, base + args.id)
        vehicle = KinematicVehicle(sc, args.id, bind, Path(args.log_dir or out), lockstep=sc.clock.mode == "lockstep")
    try:
        with open_uav_bus(sc, topo, args.id, args.zenoh_config, args.lease_ms) as bus, ExitStack() as stack:
            if vehicle is not None:
                stack.enter_context(vehicle)
            stats = LeaderProcess(sc, args.id, bus, out, start_timeout=sc.run.start_timeout, vehicle=vehicle).run()
            if stats.status == "completed":
                time.sleep(args.linger)
    except StopRequested as exc:
        print(f"fomuav leader {args.id}: stopped by {exc}", file=sys.stderr)
        return 130
    print(
        f"fomuav leader {args.id}: {stats.status} at step {stats.steps_done}, {stats.messages} messages, "
        f"{stats.wall_s:.2f} s {stats.message}",
        flush=True,
    )
    return 0 if stats.status == "completed" else (130 if stats.status == "interrupted" else 1)
