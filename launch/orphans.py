"""Children that die with their launcher: no orphaned vehicle keeping its UDP ports.

``fomuav run`` starts every process as ``fomuav --parent-pid <launcher pid> <subcommand> ...``
(:func:`fomuav_link.launch.launcher.fomuav_argv`); :func:`die_with_parent`, called by the CLI
before the subcommand runs, makes the process follow its launcher out two ways:

1. **parent-death signal**: ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` (Linux, through ctypes): the
   kernel sends SIGTERM the moment the parent dies, SIGKILL included. SIGTERM is the processes'
   normal stop: the emulator and the controllers write their logs and close their sockets.
2. **watchdog thread**: every :data:`POLL_S` it checks whether the process was re-parented
   (``os.getppid()`` changed: the parent is gone, even where prctl is missing or the parent was
   a wrapper); it then sends SIGTERM itself and, if the process is still there
   :data:`GRACE_S` later (stuck in a call that SIGTERM does not interrupt), ends it with
   ``os._exit(1)``.

A parent that died before the child got this far (between fork and prctl) is caught at once.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time

__all__ = ["POLL_S", "GRACE_S", "die_with_parent"]

PR_SET_PDEATHSIG = 1
POLL_S = 0.25
GRACE_S = 3.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _prctl_pdeathsig(sig: int) -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, sig, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int, sig: int) -> None:
    while os.getppid() == parent:
        time.sleep(POLL_S)
    os.kill(os.getpid(), sig)
    time.sleep(GRACE_S)
    os._exit(1)


def die_with_parent(parent_pid: int, sig: int = signal.SIGTERM) -> bool:
    """Arrange for this process to receive ``sig`` when its parent dies (see the module
    docstring); returns whether the kernel's parent-death signal is set (else the watchdog alone)."""
    armed = _prctl_pdeathsig(int(sig))
    parent = os.getppid()
    if parent != parent_pid and not _alive(parent_pid):
        os.kill(os.getpid(), sig)  # the launcher died before we got here
    threading.Thread(target=_watch, args=(parent, int(sig)), name="die-with-parent", daemon=True).start()
    return armed
