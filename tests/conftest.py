"""Test-suite wide helpers: this folder is on sys.path, so ``_ports`` imports everywhere.

The end of the session: pythonfmu's FMU binaries, which the FMU-swap tests load into this
process, have a destructor that runs at process exit (``finalizePythonInterpreter``) and reads
memory the C++ runtime freed just before it (valgrind: "Invalid read ... block free'd by
__run_exit_handlers"). Now and then that corrupts the heap, and the next library's exit code
aborts (``malloc(): unsorted double linked list corrupted``, exit 134) after every test passed.
So once pytest has written its report, a session that loaded an FMU binary ends without running
the libraries' exit code, with pytest's own exit status.
"""

from __future__ import annotations

import os
import sys

import pytest

_STATUS: list[int] = []


def _fmu_binary_loaded() -> bool:
    try:
        with open("/proc/self/maps") as fh:
            return any("/binaries/linux64/" in line for line in fh)
    except OSError:
        return False


def pytest_sessionfinish(session, exitstatus):
    _STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if _STATUS and _fmu_binary_loaded():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_STATUS[-1])
