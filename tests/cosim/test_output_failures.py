"""A full or read-only output file system: ``fomuav run`` fails cleanly (one line naming the path
and the error, exit 1, status io_error), every tlog parses to its last record, no temporary file
is left. Real file systems: a 1 MiB tmpfs (mounted here; root needed) and a read-only remount."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from fomuav_link.launch.swarm import swarm_scenario, with_fields
from pymavlink import mavutil

from fomuav_link.scenario import dump_scenario_toml
from fomuav_link.transport.tlog import read_tlog


@pytest.fixture
def tmpfs(tmp_path):
    """A 1 MiB tmpfs mounted under tmp_path (skipped where mounting is not allowed)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _scenario_file(tmp_path, port_block, duration: float) -> Path:
    sc = swarm_scenario(2, 1, duration=duration)
    sc = with_fields(
        sc,
        sitl={"base_port": port_block(3), "lockstep_timeout": 2.0},
        zenoh={"base_port": port_block(4)},
        run={"start_timeout": 120.0},
    )
    path = tmp_path / "sc.toml"
    path.write_text(dump_scenario_toml(sc))
    return path


def _run(scenario: Path, out: Path, timeout: float = 180) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "fomuav_link", "run", str(scenario), "--out", str(out)]
    cmd += ["--quiet", "--no-plots", "--no-csv"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _one_io_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = [x for x in (proc.stdout + proc.stderr).splitlines() if x.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("fomuav run: io_error: cannot write "), lines[0]
    assert "Traceback" not in proc.stderr
    return lines[0]


def _no_temporary_files(root: Path) -> None:
    left = [p for p in root.rglob("*") if ".tmp" in p.name or p.name.startswith(".fomuav-probe")]
    assert left == [], left


def test_read_only_or_non_directory_out_fails_before_any_process_starts(tmp_path, tmpfs, port_block):
    scenario = _scenario_file(tmp_path, port_block, duration=1.0)
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    proc = _run(scenario, tmpfs / "run")
    assert proc.returncode == 1
    line = _one_io_error_line(proc)
    assert f"{tmpfs / 'run'}: [Errno 30] Read-only file system" in line, line
    (tmp_path / "a_file").write_text("x")
    proc = _run(scenario, tmp_path / "a_file")
    assert proc.returncode == 1
    assert "[Errno 20] Not a directory" in _one_io_error_line(proc)


def test_too_small_for_the_run_is_refused_by_the_preflight(tmp_path, tmpfs, port_block):
    scenario = _scenario_file(tmp_path, port_block, duration=60.0)  # ~23 MB of output
    proc = _run(scenario, tmpfs / "run")
    assert proc.returncode == 1
    line = _one_io_error_line(proc)
    assert "No space left on device: the run needs about" in line and "MB free" in line, line
    assert not (tmpfs / "run" / "logs").exists()  # nothing was started
    _no_temporary_files(tmpfs)


@pytest.mark.slow
def test_disk_full_during_the_run_stops_cleanly_with_whole_records(tmp_path, tmpfs, port_block):
    scenario = _scenario_file(tmp_path, port_block, duration=3.0)
    out = tmpfs / "run"
    filled = threading.Event()

    def fill_once_started():  # another process fills the disk just after the preflight passed
        deadline = time.monotonic() + 120
        while not (out / "scenario.toml").exists() and time.monotonic() < deadline:
            time.sleep(0.005)
        with open(tmpfs / "filler", "wb") as fh:
            free = os.statvfs(tmpfs).f_bavail * os.statvfs(tmpfs).f_frsize
            fh.write(b"\0" * max(0, free - 96 * 1024))  # leave ~96 KB: the run fills it mid-way
        filled.set()

    th = threading.Thread(target=fill_once_started)
    th.start()
    try:
        proc = _run(scenario, out)
    finally:
        th.join(130)
    assert filled.is_set()
    assert proc.returncode == 1, proc.stdout + proc.stderr
    line = _one_io_error_line(proc)
    print(line)
    assert "No space left on device" in line and str(tmpfs) in line, line
    tlogs = sorted((out / "vehicles").glob("*.tlog"))
    assert len(tlogs) == 3  # 2 followers and the leader (leaders are vehicles too)
    for t in tlogs:
        log = read_tlog(t)
        assert log.trailing_bytes == 0, (t.name, log.trailing_bytes)
        assert len(log.records) > 50, (t.name, len(log.records))
        mlog = mavutil.mavlink_connection(str(t))
        n = 0
        while (m := mlog.recv_msg()) is not None:
            assert m.get_type() != "BAD_DATA", t.name
            n += 1
        assert n == len(log.records) and mlog.f.tell() == t.stat().st_size
        print(f"{t.name}: {n} records, parses to its end")
    _no_temporary_files(tmpfs)
