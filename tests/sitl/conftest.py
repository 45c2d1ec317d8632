"""Fixtures of the SITL tests: a fault-free scenario file and vehicle processes on free ports."""

from __future__ import annotations

import fcntl
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from mavclient import free_port_block, spawn_sitl, stop
from sitl_scenarios import clean_scenario_dict

from fomuav_link.scenario import dump_scenario_toml, parse_scenario


@pytest.fixture
def scenario_file(tmp_path) -> Path:
    """A fault-free Example 2 (dt 10 ms, 10 plant substeps, 1 s) as a TOML file."""
    sc = parse_scenario(clean_scenario_dict())
    path = tmp_path / "clean.toml"
    path.write_text(dump_scenario_toml(sc))
    return path


class Vehicles:
    """Started ``fomuav sitl`` processes; all stopped (SIGINT) at teardown."""

    def __init__(self, tmp_path: Path):
        self.tmp_path = tmp_path
        self.procs = []

    def start(self, ids: str, *extra: str, n_ports: int = 1, log_dir: Path | None = None):
        base = free_port_block(n_ports)
        log_dir = log_dir or self.tmp_path / f"logs_{len(self.procs)}"
        flag = ["--id", ids] if "-" not in ids and "," not in ids else ["--ids", ids]
        proc = spawn_sitl([*flag, "--port", str(base), *extra], log_dir)
        self.procs.append(proc)
        return proc, base, log_dir

    def close(self):
        for p in self.procs:
            stop(p)


@pytest.fixture
def vehicles(tmp_path):
    v = Vehicles(tmp_path)
    try:
        yield v
    finally:
        v.close()


DEFAULT_PORTS_LOCK = "/tmp/fomuav-default-ports.lock"


@pytest.fixture
def default_ports():
    """Exclusive use of PX4's fixed default ports (14540, 14550, 14580, 18570...) for the test:
    other agents run tests on this machine concurrently (common.md)."""
    with open(DEFAULT_PORTS_LOCK, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
