"""Realtime quality in the result: a realtime run under a CPU hog ends ``degraded`` with its
figures (late-step and deadline-miss shares, step lag and latency percentiles) in the message,
metrics.json and report.md; the same run without the hog is measured beside it."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from fomuav_link.launch.run_cli import run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields

pytestmark = pytest.mark.slow


def _realtime(port_block):
    sc = swarm_scenario(2, 1, duration=2.0)
    return with_fields(
        sc,
        clock={"mode": "realtime"},
        sitl={"base_port": port_block(3), "lockstep_timeout": 5.0},
        zenoh={"base_port": port_block(4)},
        run={"start_timeout": 120.0},
        vehicle={"setpoint_timeout": 5.0},
    )


def test_a_cpu_hog_makes_a_realtime_run_degraded_with_its_figures(tmp_path, port_block):
    idle = run_distributed(_realtime(port_block), tmp_path / "idle", plots=False, csv=False)
    assert idle.supervision.status in ("completed", "degraded"), idle.supervision.message
    idle_rt = idle.info["realtime"]
    print(f"idle: {idle.supervision.status}: {idle.info['realtime_summary']}")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(3 * (os.cpu_count() or 2))]
    try:
        hog = run_distributed(_realtime(port_block), tmp_path / "hog", plots=False, csv=False)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    s = hog.supervision
    print(f"hog: {s.status}: {hog.info['realtime_summary']}")
    rt = hog.info["realtime"]
    assert s.status == "degraded", s.message
    assert rt["late_share"] > 5 * rt["max_late_share"], rt  # clearly over, not at the edge
    assert rt["late_share"] > idle_rt["late_share"]
    assert s.message.startswith("real time degraded: ") and "steps late (limit 1 %)" in s.message
    assert "step lag p50" in s.message and "deadline misses" in s.message
    metrics = json.loads((tmp_path / "hog" / "metrics.json").read_text())
    assert metrics["status"] == "degraded" and metrics["realtime"]["late_share"] == rt["late_share"]
    assert metrics["realtime"]["step_lag_s"]["p99"] > 0
    report = (tmp_path / "hog" / "report.md").read_text()
    assert "**degraded**" in report and "real time degraded" in report
