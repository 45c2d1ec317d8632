"""Fixtures of the SITL tests: a fault-free scenario file and vehicle processes on free ports."""

from __future__ import annotations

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
