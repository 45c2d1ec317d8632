"""``fomuav run`` as a user sees it off a terminal: phases and periodic progress in a log file,
and a process that fails shows its name and the cause from its log on the terminal (real
processes, real sockets, free ports)."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys

import pytest
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link.report import undocumented_files
from fomuav_link.scenario import dump_scenario_toml


def _scenario_file(tmp_path, port_block, duration):
    sc = swarm_scenario(2, 1, duration=duration)
    sc = with_fields(
        sc,
        sitl={"base_port": port_block(3), "lockstep_timeout": 5.0},
        zenoh={"base_port": port_block(4)},
        run={"start_timeout": 120.0},
        vehicle={"setpoint_timeout": 5.0},
    )
    path = tmp_path / "swarm.toml"
    path.write_text(dump_scenario_toml(sc))
    return sc, path


def _run(path, out, *extra, timeout=240):
    log = out.parent / "terminal.log"
    with open(log, "w") as fh:  # stdout and stderr to a file: not a terminal
        proc = subprocess.run(
            [sys.executable, "-m", "fomuav_link", "run", str(path), "--out", str(out), *extra],
            stdout=fh,
            stderr=subprocess.STDOUT,
            timeout=timeout,
        )
    return proc.returncode, log.read_text()


@pytest.mark.slow
def test_a_run_piped_to_a_file_shows_the_phases_and_periodic_progress(tmp_path, port_block):
    _sc, path = _scenario_file(tmp_path, port_block, duration=3.0)
    rc, text = _run(path, tmp_path / "run", "--no-csv")
    assert rc == 0, text
    assert "\r" not in text and "\x1b" not in text  # no terminal control in a log
    phases = [
        "starting 4 processes",
        "all 4 processes alive after",
        "stepping 300 steps of 0.01 s",
        "completed; stopping the processes",
        "reading the logs",
        "writing plots",
        "writing report.md",
    ]
    at = [text.find(p) for p in phases]
    assert all(i >= 0 for i in at) and at == sorted(at), text
    pcts = [int(p) for p in re.findall(r"\(lockstep\): +(\d+) % t [\d.]+/3\.0 s", text)]
    assert len(pcts) >= 2 and pcts[-1] == 100 and pcts == sorted(pcts), text
    assert re.search(r"\d+ % t [\d.]+/3\.0 s +[\d.]+x real time +ETA", text), text
    assert "completed after" in text  # the summary on stdout, after the progress
    out = tmp_path / "run"
    assert undocumented_files(out) == [] and not (out / "scenario.resolved.toml").exists()
    report = (out / "report.md").read_text()
    for link in ("vehicles/vehicle_0.tlog", "statistics.json", "processes.json", "logs/vehicles.log"):
        assert f"[{link}]({link})" in report, link
    assert "This run is distributed (`fomuav run`)" in report and "| n/a |" not in report
    # --quiet: the summary only
    rc, quiet = _run(path, tmp_path / "quiet", "--quiet", "--no-plots", "--no-csv")
    assert rc == 0 and "starting" not in quiet and " % t " not in quiet and "completed after" in quiet, quiet


@pytest.mark.slow
def test_a_port_clash_prints_the_failed_process_and_the_cause(tmp_path, port_block):
    sc, path = _scenario_file(tmp_path, port_block, duration=2.0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind((sc.sitl.host, sc.sitl.base_port))  # vehicle 0's port is taken
        rc, text = _run(path, tmp_path / "run", "--no-plots", "--no-csv")
    assert rc == 1, text
    assert re.search(r"vehicles \(pid \d+\) lost while starting: exit status 1", text), text
    assert "[Errno 98] Address already in use" in text
    assert f"{sc.sitl.host}:{sc.sitl.base_port}" in text
    assert "last lines of" in text and "logs/vehicles.log" in text
    info = json.loads((tmp_path / "run" / "processes.json").read_text())
    lost = [p for p in info["processes"] if p["lost"]]
    assert [p["name"] for p in lost] == ["vehicles"]
    assert any("Address already in use" in line for line in lost[0]["log_tail"])


@pytest.mark.slow
def test_processes_not_alive_in_time_are_named_lost_with_their_logs(tmp_path, port_block):
    _sc, path = _scenario_file(tmp_path, port_block, duration=2.0)
    rc, text = _run(path, tmp_path / "run", "--start-timeout", "0.05", "--no-plots", "--no-csv")
    assert rc == 1, text
    assert "not alive after 0 s (run.start_timeout)" in text
    info = json.loads((tmp_path / "run" / "processes.json").read_text())
    lost = {p["name"]: p for p in info["processes"] if p["lost"]}
    assert lost and all(p["detected_by"] == "start_timeout" for p in lost.values())
    assert set(lost) <= {"leader 2", "controller 0", "controller 1"}  # the zenoh processes
