"""Checks made before ``fomuav run`` starts any process.

:func:`check_scenario`: what the scenario's own validation (:mod:`fomuav_link.scenario`: types,
ranges, upper bounds, UTF-8) cannot know because it depends on running *distributed* on *this*
machine -- the lockstep clock's millisecond stamps, host names that resolve, ``sitl.out``
endpoints, every follower reachable from a leader, and the memory the run would take against
the memory available. Each problem raises :class:`~fomuav_link.errors.ScenarioError` naming the
field (exit 2); what is possible but physically pointless (a vertical actuator bound below the
vehicle's weight: it cannot hover, as in the article's printed bound) comes back as a warning.

:func:`check_output`: the run directory can be created and written (a probe file is created and
removed), and its file system has room for the run's estimated output
(:func:`estimate_output_bytes`). Failures raise :class:`~fomuav_link.errors.OutputError` naming
the path, so ``fomuav run`` ends at once with one line, status ``io_error`` and exit 1, instead of
starting a dozen processes that then fail one by one.
"""

from __future__ import annotations

import errno
import os
import socket
from pathlib import Path

from fomuav_link.errors import OutputError, ScenarioError, TopologyError
from fomuav_link.scenario import Scenario
from fomuav_link.timebase import lockstep_dt_problem

__all__ = [
    "BYTES_PER_FOLLOWER_STEP",
    "BYTES_PER_LEADER_STEP",
    "estimate_output_bytes",
    "estimate_memory_bytes",
    "check_output",
    "check_scenario",
]

#: output bytes per follower and control step, measured on Example 2 runs (signed links): the
#: vehicle's .tlog ~300, its npz ~125, the controller's npz ~200, timeseries.npz ~210 (+ ~320 for
#: timeseries.csv), rounded up
BYTES_PER_FOLLOWER_STEP = {"tlog": 360, "vehicle_npz": 130, "controller_npz": 210, "timeseries": 220, "csv": 340}
#: a leader's npz and its share of timeseries.npz/.csv
BYTES_PER_LEADER_STEP = 120
_FIXED = 256 * 1024  # logs, JSON, report, scenario files
_PLOTS = 2 * 1024 * 1024  # the PNGs (measured ~1 MB for Example 2)


def estimate_output_bytes(sc: Scenario, *, plots: bool = True, csv: bool = True) -> int:
    """Bytes a distributed run of ``sc`` writes in its run directory (an upper estimate)."""
    per = sum(v for k, v in BYTES_PER_FOLLOWER_STEP.items() if csv or k != "csv")
    steps = sc.clock.steps + 1
    return steps * (len(sc.followers) * per + len(sc.leaders) * BYTES_PER_LEADER_STEP) + _FIXED + plots * _PLOTS


def check_output(out: str | os.PathLike, sc: Scenario, *, plots: bool = True, csv: bool = True) -> int:
    """Create ``out`` (and its parents), prove it writable, check the free space; returns the
    estimate in bytes. Raises OutputError naming the path."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, OSError(errno.ENOTDIR, os.strerror(errno.ENOTDIR)))
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".fomuav-probe-{os.getpid()}"
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.write(fd, b"probe\n")
        finally:
            os.close(fd)
            probe.unlink()
        st = os.statvfs(out)
    except OSError as exc:
        raise OutputError(exc.filename or out, exc) from None
    need = estimate_output_bytes(sc, plots=plots, csv=csv)
    free = st.f_bavail * st.f_frsize
    if free < need:
        raise OutputError(
            out,
            OSError(
                errno.ENOSPC,
                f"{os.strerror(errno.ENOSPC)}: the run needs about {need / 1e6:.1f} MB "
                f"({sc.clock.steps} steps, {len(sc.followers)} followers, {len(sc.leaders)} leaders), "
                f"{free / 1e6:.1f} MB free",
            ),
        )
    return need


#: memory per follower and control step kept by the processes of a run, bytes: the emulator's
#: recorder (~110), the controller's records (~185), the launcher's RunResult (~330), rounded up
_MEMORY_PER_FOLLOWER_STEP = 700
_MEMORY_PER_LEADER_STEP = 100
_MEMORY_FIXED = 200 * 1024 * 1024  # interpreters, numpy, zenoh sessions of a dozen processes


def estimate_memory_bytes(sc: Scenario) -> int:
    """Memory (bytes) the processes of a distributed run of ``sc`` hold at the end of the run:
    per-step records, and with ``numerics.memory = "full"`` the fractional histories (plant:
    position and velocity at every plant step; controller: e, m_hat and the NN weights)."""
    steps = sc.clock.steps + 1
    n_f, n_l = len(sc.followers), len(sc.leaders)
    total = steps * (n_f * _MEMORY_PER_FOLLOWER_STEP + n_l * _MEMORY_PER_LEADER_STEP) + _MEMORY_FIXED
    if sc.numerics.memory == "full":
        plant = steps * sc.clock.plant_substeps * 6 * 8
        controller = steps * (3 + 1 + 3 * sc.controller.nn.centres) * 8
        total += n_f * (plant + controller)
    return total


def _available_memory() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _resolves(host: str) -> str | None:
    try:
        socket.getaddrinfo(host, None, socket.AF_INET)
    except (OSError, UnicodeError) as exc:
        return str(exc)
    return None


def check_scenario(sc: Scenario) -> list[str]:
    """Raise ScenarioError naming the field of the first problem (see the module docstring);
    return the warnings."""
    from fomuav_link.network import Topology
    from fomuav_link.transport.mavlink_endpoint import parse_udp_url

    if sc.clock.mode == "lockstep":
        problem = lockstep_dt_problem(sc.clock.dt)
        if problem:
            raise ScenarioError("clock.dt", problem)
    for field, host in (("sitl.host", sc.sitl.host), ("zenoh.host", sc.zenoh.host)):
        why = _resolves(host)
        if why:
            raise ScenarioError(field, f"host {host!r} does not resolve: {why}")
    for i, url in enumerate(sc.sitl.out):
        try:
            host, _ = parse_udp_url(url)
        except ValueError as exc:
            raise ScenarioError(f"sitl.out[{i}]", str(exc).split(": ", 1)[-1]) from None
        why = _resolves(host)
        if why:
            raise ScenarioError(f"sitl.out[{i}]", f"host {host!r} does not resolve: {why}")
    try:
        Topology.from_scenario(sc)
    except TopologyError as exc:
        raise ScenarioError("network.links", str(exc)) from None
    need, have = estimate_memory_bytes(sc), _available_memory()
    if have is not None and need > 0.8 * have:
        field = "numerics.memory" if sc.numerics.memory == "full" else "clock.duration"
        raise ScenarioError(
            field,
            f"the run would need about {need / 2**30:.1f} GiB of memory ({sc.clock.steps} steps, "
            f"{len(sc.followers)} followers, memory {sc.numerics.memory!r}); {have / 2**30:.1f} GiB are available",
        )
    warnings = []
    for i, f in enumerate(sc.followers):
        weight = f.vehicle.max_mass * sc.model.g
        top = f.vehicle.saturation.upper[2]
        if top <= weight:
            warnings.append(
                f"followers[{i}].vehicle.saturation.upper: vertical bound {top:g} N is not above the weight "
                f"{weight:.4g} N of {f.vehicle.max_mass:g} kg: the vehicle cannot hover (SPEC 3.4)"
            )
    return warnings
