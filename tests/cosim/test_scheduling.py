"""How a run's processes are scheduled: SCHED_BATCH for every process of a lockstep run (fewer
wake-up preemptions), but never for the emulator of a realtime run, which keeps the clock and
must preempt a controller when its step falls due. Checked on real child processes."""

from __future__ import annotations

import os
import sys

import pytest
from fomuav_link.launch.launcher import ProcessSpec, Supervisor
from fomuav_link.launch.run_cli import RunOptions, build_plan
from fomuav_link.launch.swarm import swarm_scenario, with_fields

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
