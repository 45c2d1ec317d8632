"""Shared helpers of the co-simulation tests: free port blocks on 127.0.0.1."""

from __future__ import annotations

import random
import socket

import pytest


def _free(port: int) -> bool:
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_port_block(n: int) -> int:
    """First port of ``n`` consecutive ports free for TCP and UDP on 127.0.0.1 right now."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20000, 60000 - n)
        if all(_free(base + i) for i in range(n)):
            return base
    raise RuntimeError(f"no block of {n} free ports found")


@pytest.fixture
def port_block():
    return free_port_block
