"""What every UAV process (follower controller, leader) shares: arguments, stop signals,
who talks to whom, how its zenoh session joins the network.

Processes are started by ``fomuav run`` (controllers/launcher.py) but can be started by hand
on any host: everything they need is the scenario file, their id, and the zenoh endpoints
(``scenario.zenoh`` or ``--zenoh-config``).
"""

from __future__ import annotations

import argparse
import os
import signal
from pathlib import Path

from fomuav_link.network import Topology
from fomuav_link.scenario import Scenario, load_scenario
from fomuav_link.transport.zenoh_bus import ZenohBus, ZenohEndpoints, mesh_endpoints, router_endpoints

__all__ = [
    "StopRequested",
    "install_stop_handlers",
    "add_process_arguments",
    "load_process_scenario",
    "senders_of",
    "receivers_of",
    "uav_endpoints",
    "open_uav_bus",
    "set_batch_scheduling",
]


class StopRequested(BaseException):
    """SIGINT or SIGTERM arrived: finish the step, write the logs, close the session, exit 130.

    A BaseException so that no ``except Exception`` on the way swallows it."""


def _raise_stop(signum, _frame):
    raise StopRequested(signal.Signals(signum).name)


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM raise :class:`StopRequested` in the main thread."""
    signal.signal(signal.SIGINT, _raise_stop)
    signal.signal(signal.SIGTERM, _raise_stop)


def set_batch_scheduling() -> bool:
    """Ask for SCHED_BATCH (SPEC 7: -0.5 ms a step for a CPU-bound lockstep swarm); False if refused."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        return True
    except OSError:
        return False


def _id_list(text: str) -> tuple[int, ...]:
    try:
        ids = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an id or a comma list of ids, got {text!r}") from None
    if len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"duplicate ids in {text!r}")
    return ids


def add_process_arguments(parser: argparse.ArgumentParser, role: str, many: bool = False) -> None:
    """``--id``, ``--scenario``, ``--out``, ``--zenoh-config``, ``--lease-ms``. With ``many``,
    ``--id`` takes a comma list (a process hosting several) and parses to a tuple."""
    if many:
        parser.add_argument(
            "--id", type=_id_list, required=True, help=f"global id(s) of the {role}(s): I or I,J,K (0-based)"
        )
    else:
        parser.add_argument(
            "--id", type=int, required=True, help=f"global id of the {role} (0-based, as in the scenario)"
        )
    parser.add_argument(
        "--scenario",
        default=None,
        help="scenario TOML file or built-in name (default: example2); use the run's resolved file",
    )
    parser.add_argument("--out", default=".", help="directory for this process's signal log (default: .)")
    parser.add_argument(
        "--zenoh-config", default=None, help="zenoh JSON5 config file; its settings win over scenario.zenoh"
    )
    parser.add_argument(
        "--lease-ms",
        type=int,
        default=3000,
        help="zenoh link lease, ms: a frozen peer is declared gone after it (default 3000)",
    )
    parser.add_argument("--no-sched-batch", action="store_true", help="do not ask for SCHED_BATCH scheduling")


def load_process_scenario(args) -> tuple[Scenario, Path]:
    """The scenario named by ``args.scenario`` and the output directory (created)."""
    sc = load_scenario(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return sc, out


def senders_of(topology: Topology, uav: int) -> tuple[int, ...]:
    """Ids a follower listens to, in neighbour order (empty for a leader)."""
    if uav not in topology.follower_ids:
        return ()
    return tuple(ln.sender for ln in topology.neighbours(uav))


def receivers_of(topology: Topology, uav: int) -> tuple[int, ...]:
    """Followers that listen to ``uav``, in id order."""
    return tuple(f for f in topology.follower_ids if uav in senders_of(topology, f))


def outgoing_delays(topology: Topology, uav: int) -> list[float]:
    """Delays (s) of the links on which ``uav`` is the sender."""
    return [ln.delay_s for f in topology.follower_ids for ln in topology.neighbours(f) if ln.sender == uav]


def uav_endpoints(sc: Scenario, topology: Topology, uav: int | tuple[int, ...], lease_ms: int = 3000) -> ZenohEndpoints:
    """How UAV ``uav``'s session (or the session of a process hosting the UAVs of a tuple) joins: a
    mesh peer linked to everyone it exchanges states with (both directions, so whichever starts
    second connects at once) and to the launcher's monitor, or a client of the router
    (scenario.zenoh.topology)."""
    z = sc.zenoh
    n_uav = len(sc.followers) + len(sc.leaders)
    if z.topology == "router":
        return router_endpoints(z.host, z.base_port, n_uav, lease_ms=lease_ms)
    uavs = (uav,) if isinstance(uav, int) else tuple(uav)
    partners = {p for u in uavs for p in (*senders_of(topology, u), *receivers_of(topology, u))}
    return mesh_endpoints(z.host, z.base_port, uavs, n_uav, partners, lease_ms=lease_ms)


def open_uav_bus(
    sc: Scenario, topology: Topology, uav: int | tuple[int, ...], zenoh_config: str | None, lease_ms: int
) -> ZenohBus:
    """Open the UAV's zenoh session (close it: ``with``)."""
    return ZenohBus.open(sc.zenoh.run, uav_endpoints(sc, topology, uav, lease_ms), zenoh_config)
