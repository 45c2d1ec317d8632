"""Free port blocks on a host (one rule for the tests and for ``fomuav run``).

Blocks are drawn below the kernel's ephemeral range (``ip_local_port_range``): a port in that
range can be taken at any moment by an outgoing connection (zenoh's own TCP links among them),
so a block that was free when checked could be gone when a process binds it.
"""

from __future__ import annotations

import random
import socket
from pathlib import Path

from fomuav_link.errors import TransportError

__all__ = ["free_port_block"]

_LOW = 20000


def _ephemeral_start() -> int:
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _free(port: int, host: str) -> bool:
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind((host, port))
            except OSError:
                return False
    return True


def free_port_block(n: int, host: str = "127.0.0.1") -> int:
    """First port of ``n`` consecutive ports free for TCP and UDP on ``host`` right now."""
    high = max(_LOW + n + 1, _ephemeral_start()) - n
    rng = random.Random()
    for _ in range(500):
        base = rng.randrange(_LOW, high)
        if all(_free(base + i, host) for i in range(n)):
            return base
    raise TransportError(f"no block of {n} free ports found below {high + n}")
