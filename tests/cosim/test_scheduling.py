"""How a run's processes are scheduled: SCHED_BATCH for every process of a lockstep run (fewer
wake-up preemptions), but never for the emulator of a realtime run, which keeps the clock and
must preempt a controller when its step falls due; and the environment they start with.
Checked on real child processes."""

from __future__ import annotations

import os
import sys

import pytest
from fomuav_link.launch.launcher import ProcessSpec, Supervisor
from fomuav_link.launch.run_cli import RunOptions, build_plan, run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link._procenv import THREAD_COUNT_VARIABLES, child_environment
from fomuav_link.transport.bus import MemoryBus

pytestmark = pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="Linux scheduling policies")


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_only_a_realtime_emulator_escapes_sched_batch(tmp_path, mode):
    sc = with_fields(swarm_scenario(2, 1, duration=1.0), clock={"mode": mode})
    specs = build_plan(sc, tmp_path / "scenario.toml", tmp_path / "run", RunOptions())
    vehicles = [s for s in specs if s.name.startswith("vehicle")]
    others = [s for s in specs if not s.name.startswith("vehicle")]
    assert vehicles and others
    assert all(s.batch for s in others)
    assert all(s.batch is (mode == "lockstep") for s in vehicles)


def test_the_supervisor_applies_the_policy_to_the_child(tmp_path):
    sleeper = (sys.executable, "-c", "import time; time.sleep(30)")
    specs = [
        ProcessSpec("batch", sleeper, tmp_path / "a.log", finishes=False),
        ProcessSpec("clock", sleeper, tmp_path / "b.log", finishes=False, batch=False),
    ]
    sup = Supervisor(specs, MemoryBus().session(), stop_timeout_s=2.0)
    sup.start()
    try:
        policies = {name: os.sched_getscheduler(pid) for name, pid in sup.pids.items()}
    finally:
        sup.close()
    assert policies == {"batch": os.SCHED_BATCH, "clock": os.SCHED_OTHER}
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the launcher's own policy untouched


def test_every_child_of_a_run_starts_with_one_blas_thread(tmp_path, port_block, monkeypatch):
    """numpy's OpenBLAS would start a thread pool in each of the run's processes (0.12 s of CPU
    each at start-up); a count the user set is kept. Read from the real children's environment."""
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    dump = tmp_path / "env"
    dump.mkdir()
    wrapper = tmp_path / "dump_env.sh"
    wrapper.write_text(f'#!/bin/sh\nenv > "{dump}/$$"\nexec "$@"\n')
    wrapper.chmod(0o755)
    sc = with_fields(
        swarm_scenario(2, 1, duration=0.2),
        sitl={"base_port": port_block(3)},
        zenoh={"base_port": port_block(4)},
        run={"start_timeout": 120.0},
    )
    run = run_distributed(sc, tmp_path / "run", RunOptions(wrap=lambda name: (str(wrapper),)), plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    envs = [dict(line.split("=", 1) for line in p.read_text().splitlines() if "=" in line) for p in dump.iterdir()]
    assert len(envs) == 4  # the emulator, two controllers, the leader
    assert all(e.get("OPENBLAS_NUM_THREADS") == "1" and e.get("OMP_NUM_THREADS") == "3" for e in envs)
    assert "OPENBLAS_NUM_THREADS" not in os.environ  # the launcher's own environment untouched


def test_child_environment_sets_only_what_the_user_left_unset():
    env = child_environment({"PATH": "/bin", "MKL_NUM_THREADS": "4"})
    assert env["PATH"] == "/bin" and env["MKL_NUM_THREADS"] == "4"
    assert all(env[name] == "1" for name in THREAD_COUNT_VARIABLES if name != "MKL_NUM_THREADS")
