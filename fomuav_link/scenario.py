"""Scenarios: typed dataclasses loaded from TOML and validated field by field.

A scenario is everything one run needs: the model constants, the clock, the
numerics, the vehicles (followers), the leaders, the communication network,
the controller and the process/transport settings of the distributed run.
`load_scenario(path)` reads a TOML file; `parse_scenario(mapping)` validates a
mapping; `apply_overrides(scenario, ...)` applies command-line flags, in that
order (file, then flags). Every problem raises :class:`ScenarioError` whose
``path`` names the field, e.g. ``followers[3].x0``.

Units: SI throughout (s, m, kg, N, rad, rad/s). Vectors are NEU (z up).
Vehicle ids are global and 0-based: followers first (their MAVLink ports are
``base_port + id``), then leaders; zenoh keys use the same ids.

Time signals (bias ``f_i(t)`` and disturbance ``d_i(t)``) are sums of
sinusoids per axis: ``sum amp * fn(omega * t + phase)`` with ``fn`` ``sin`` or
``cos``. The payload is a schedule of breakpoints ``{t, mass, ramp}``: from
``t`` the payload goes linearly to ``mass`` over ``ramp`` seconds (``ramp = 0``
is a step).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import tomllib
import typing
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from .errors import ScenarioError
from .fractional.soe import N_NEAR
from .kinds import (
    ClockKind,
    ControllerKind,
    MemoryKind,
    PortsKind,
    ProcessLossPolicy,
    SetpointKind,
    StartKind,
    SwitchingKind,
    VehicleProcesses,
    ZenohTopology,
)
from .timebase import whole_ratio

__all__ = [
    "PX4_API_PORT",
    "PX4_LOCAL_PORT",
    "PX4_GCS_PORT",
    "PX4_GCS_LOCAL_PORT",
    "Scenario",
    "ModelSpec",
    "ClockSpec",
    "NumericsSpec",
    "SinusoidTerm",
    "AxisSignal",
    "PayloadBreakpoint",
    "SaturationSpec",
    "VehicleSpec",
    "FollowerSpec",
    "TrajectorySpec",
    "LeaderSpec",
    "LinkSpec",
    "NetworkSpec",
    "NNSpec",
    "ControllerSpec",
    "SitlSpec",
    "AutopilotSpec",
    "ZenohSpec",
    "RunSpec",
    "PlantSpec",
    "PlantFMUSpec",
    "load_scenario",
    "parse_scenario",
    "scenario_to_dict",
    "dump_scenario_toml",
    "apply_overrides",
    "builtin_scenario",
    "BUILTIN_SCENARIOS",
]

BUILTIN_DIR = Path(__file__).parent / "scenarios"
BUILTIN_SCENARIOS = ("example1", "example2")

# Upper bounds: far beyond any useful run, low enough that a typo is refused by name instead of
# asking for terabytes of memory or days of compute.
MAX_SCENARIO_BYTES = 4 * 1024 * 1024
MAX_STEPS = 10_000_000  # control steps of a run (28 h at 10 ms)
MAX_PLANT_SUBSTEPS = 1000
MAX_NN_CENTRES = 1024
MAX_FOLLOWERS = 254  # MAVLink system ids 1..254 (255 is the controllers' own)
_KEY_CHUNK = re.compile(r"[A-Za-z0-9_.\-]+")


# --------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class ModelSpec:
    """Constants of the article's model: fractional order ``alpha`` in (0, 1] (1: the integer-order
    double integrator, ``I^0`` the identity and ``D^1`` the derivative), ``g`` in m/s^2."""

    alpha: float = 0.9
    g: float = 9.81

    def _check(self, path: str) -> None:
        _require(0.0 < self.alpha <= 1.0, f"{path}.alpha", f"must lie in (0, 1], got {self.alpha}")
        _require(self.g > 0.0, f"{path}.g", f"must be > 0, got {self.g}")


@dataclass(frozen=True)
class ClockSpec:
    """Simulated time: control step ``dt`` (s), ``plant_substeps`` plant steps per control step,
    run ``duration`` (s, a whole number of control steps), clock ``mode`` for distributed runs.
    A ``realtime`` run whose share of late steps (begun > dt/10 late) exceeds ``max_late_share``,
    or of deadline misses (> dt late, or steps a controller skipped) ``max_miss_share``, ends
    ``degraded`` with the figures."""

    dt: float = 0.01
    plant_substeps: int = 1
    duration: float = 60.0
    mode: ClockKind = "lockstep"
    max_late_share: float = 0.01
    max_miss_share: float = 0.001

    @property
    def steps(self) -> int:
        """Number of control steps of the run."""
        return int(round(self.duration / self.dt))

    @property
    def plant_dt(self) -> float:
        """Internal plant step, s."""
        return self.dt / self.plant_substeps

    def _check(self, path: str) -> None:
        _require(math.isfinite(self.dt) and self.dt > 0, f"{path}.dt", f"must be a finite number > 0, got {self.dt}")
        _require(
            self.plant_substeps >= 1, f"{path}.plant_substeps", f"must be an integer >= 1, got {self.plant_substeps}"
        )
        _require(
            math.isfinite(self.duration) and self.duration > 0, f"{path}.duration", f"must be > 0, got {self.duration}"
        )
        _require(
            whole_ratio(self.duration, self.dt) is not None,
            f"{path}.duration",
            f"must be a whole number of control steps dt={self.dt} (duration/dt = {self.duration / self.dt})",
        )
        _require(
            self.steps <= MAX_STEPS,
            f"{path}.duration",
            f"{self.duration} s is {self.steps} control steps of {self.dt} s; at most {MAX_STEPS} are allowed",
        )
        for name in ("max_late_share", "max_miss_share"):
            v = getattr(self, name)
            _require(0 <= v <= 1, f"{path}.{name}", f"must lie in [0, 1], got {v}")
        _require(
            self.plant_substeps <= MAX_PLANT_SUBSTEPS,
            f"{path}.plant_substeps",
            f"must be <= {MAX_PLANT_SUBSTEPS}, got {self.plant_substeps}",
        )


@dataclass(frozen=True)
class NumericsSpec:
    """Fractional memory: ``memory`` ``soe`` (default, sum of exponentials to relative ``soe_tol``
    over ``soe_horizon`` s; 0 means the run's duration) or ``full`` (exact, O(n) a step)."""

    memory: MemoryKind = "soe"
    soe_tol: float = 1e-10
    soe_horizon: float = 0.0

    def horizon(self, clock: ClockSpec) -> float:
        """The SOE horizon actually used, s (at least the run's duration)."""
        return self.soe_horizon if self.soe_horizon > 0 else clock.duration

    def _check(self, path: str) -> None:
        _require(0 < self.soe_tol < 1e-2, f"{path}.soe_tol", f"must lie in (0, 1e-2), got {self.soe_tol}")
        _require(self.soe_horizon >= 0, f"{path}.soe_horizon", f"must be >= 0 (0 = duration), got {self.soe_horizon}")


@dataclass(frozen=True)
class SinusoidTerm:
    """One term ``amp * fn(omega * t + phase)``: amp in the signal's unit, omega rad/s, phase rad."""

    amp: float
    omega: float = 0.0
    phase: float = 0.0
    fn: Literal["sin", "cos"] = "sin"


@dataclass(frozen=True)
class AxisSignal:
    """A vector time signal, NEU: a sum of sinusoid terms for each axis (empty = 0)."""

    x: tuple[SinusoidTerm, ...] = ()
    y: tuple[SinusoidTerm, ...] = ()
    z: tuple[SinusoidTerm, ...] = ()

    def axes(self) -> tuple[tuple[SinusoidTerm, ...], tuple[SinusoidTerm, ...], tuple[SinusoidTerm, ...]]:
        return (self.x, self.y, self.z)


@dataclass(frozen=True)
class PayloadBreakpoint:
    """From time ``t`` (s) the payload moves linearly to ``mass`` (kg) over ``ramp`` s (0 = step)."""

    t: float
    mass: float
    ramp: float = 0.0


@dataclass(frozen=True)
class SaturationSpec:
    """Per-axis actuator force bounds, N, NEU: ``lower[j] <= u_j <= upper[j]``."""

    lower: tuple[float, float, float] = (-5.0, -5.0, 0.0)
    upper: tuple[float, float, float] = (5.0, 5.0, 45.0)

    def _check(self, path: str) -> None:
        for j in range(3):
            _require(
                self.lower[j] < self.upper[j],
                f"{path}.lower",
                f"lower[{j}]={self.lower[j]} must be < upper[{j}]={self.upper[j]}",
            )


@dataclass(frozen=True)
class VehicleSpec:
    """A follower vehicle's physics: airframe mass ``m_u`` (kg, what its autopilot knows), payload
    schedule, actuator effectiveness ``G = diag(effectiveness)``, bias ``f(t)`` (N), saturation,
    disturbance ``d(t)`` (N), ``max_thrust`` (N, for attitude + normalised-thrust setpoints),
    ``setpoint_timeout`` (s) before the failsafe holds hover thrust."""

    m_u: float = 1.5
    payload: tuple[PayloadBreakpoint, ...] = (PayloadBreakpoint(t=0.0, mass=0.0),)
    effectiveness: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bias: AxisSignal = AxisSignal()
    disturbance: AxisSignal = AxisSignal()
    saturation: SaturationSpec = SaturationSpec()
    max_thrust: float = 45.0
    setpoint_timeout: float = 0.5

    def _check(self, path: str) -> None:
        _require(self.m_u > 0, f"{path}.m_u", f"must be > 0 kg, got {self.m_u}")
        _require(len(self.payload) >= 1, f"{path}.payload", "needs at least one breakpoint")
        last = -math.inf
        for i, bp in enumerate(self.payload):
            p = f"{path}.payload[{i}]"
            _require(bp.t >= 0, f"{p}.t", f"must be >= 0, got {bp.t}")
            _require(bp.t >= last, f"{p}.t", f"breakpoints must be in time order ({bp.t} < {last})")
            _require(bp.mass >= 0, f"{p}.mass", f"must be >= 0 kg, got {bp.mass}")
            _require(bp.ramp >= 0, f"{p}.ramp", f"must be >= 0 s, got {bp.ramp}")
            last = bp.t + bp.ramp
        for j, g in enumerate(self.effectiveness):
            _require(0 < g <= 1, f"{path}.effectiveness", f"entry {j} must lie in (0, 1], got {g}")
        self.saturation._check(f"{path}.saturation")
        _require(self.max_thrust > 0, f"{path}.max_thrust", f"must be > 0 N, got {self.max_thrust}")
        _require(self.setpoint_timeout > 0, f"{path}.setpoint_timeout", f"must be > 0 s, got {self.setpoint_timeout}")

    @property
    def max_mass(self) -> float:
        """Largest total mass over the schedule, kg."""
        return self.m_u + max(bp.mass for bp in self.payload)


@dataclass(frozen=True)
class FollowerSpec:
    """A follower: global ``id``, initial position ``x0`` (m, NEU) and a-order velocity ``v0``;
    ``vehicle`` overrides the scenario's default vehicle for this follower (resolved at load)."""

    id: int
    x0: tuple[float, float, float]
    v0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vehicle: VehicleSpec | None = None


@dataclass(frozen=True)
class TrajectorySpec:
    """A leader's reference.

    ``kind = "circle"``: ``x = cx + radius cos(omega t + phase)``, ``y = cy + radius sin(omega t + phase)``,
    ``z = height`` (omega signed, rad/s). ``kind = "polyline"``: ``waypoints`` rows ``[t, x, y, z]``,
    linear in between, held after the last one.
    """

    kind: Literal["circle", "polyline"] = "circle"
    radius: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    height: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)
    waypoints: tuple[tuple[float, float, float, float], ...] = ()

    def _check(self, path: str) -> None:
        if self.kind == "circle":
            _require(self.radius >= 0, f"{path}.radius", f"must be >= 0 m, got {self.radius}")
        else:
            _require(len(self.waypoints) >= 1, f"{path}.waypoints", "a polyline needs at least one waypoint")
            times = [w[0] for w in self.waypoints]
            _require(times == sorted(times), f"{path}.waypoints", "waypoint times must increase")


@dataclass(frozen=True)
class LeaderSpec:
    """A leader: global ``id`` and its reference trajectory."""

    id: int
    trajectory: TrajectorySpec


@dataclass(frozen=True)
class LinkSpec:
    """A directed link: ``receiver`` (a follower) hears ``sender`` (follower or leader) with
    ``weight`` (a_ij or b_ik > 0) after ``delay`` s (negative: the network's default)."""

    sender: int
    receiver: int
    weight: float = 1.0
    delay: float = -1.0


@dataclass(frozen=True)
class NetworkSpec:
    """The communication graph: directed ``links`` and the default per-link ``delay`` (s)."""

    delay: float = 0.08
    links: tuple[LinkSpec, ...] = ()

    def link_delay(self, link: LinkSpec) -> float:
        """Delay of one link, s."""
        return self.delay if link.delay < 0 else link.delay


@dataclass(frozen=True)
class NNSpec:
    """Gaussian RBF approximator of the lumped uncertainty: ``centres`` basis functions over the
    normalised containment errors ``z = [e, ev] / span`` with ``width`` (in units of z)."""

    enabled: bool = True
    centres: int = 9
    width: float = 1.0
    span: float = 2.0


@dataclass(frozen=True)
class ControllerSpec:
    """The follower controller (article section 3, corrected per SPEC section 3).

    ``kind``: ``ftag`` (corrected), ``published`` (as printed) or ``baseline`` (ftag without mass
    adaptation and NN). ``switching``: ``sign`` or ``boundary`` (``sat(s/phi)``). ``m_min``/``m_max``
    bound the mass projection (kg). ``setpoint``: how the controller's force reaches its vehicle over
    MAVLink: ``force`` (our extension), ``acceleration`` or ``attitude`` (quaternion + thrust).
    """

    kind: ControllerKind = "ftag"
    lambda1: float = 2.0
    lambda2: float = 1.6
    rho: float = 0.6
    k1: float = 3.2
    k2: float = 1.4
    gamma_m: float = 1.0
    gamma_w: float = 1.8
    m_hat0: float = 1.7
    m_min: float = 0.5
    m_max: float = 10.0
    switching: SwitchingKind = "sign"
    phi: float = 0.05
    nn: NNSpec = NNSpec()
    setpoint: SetpointKind = "force"

    def _check(self, path: str) -> None:
        for name in ("lambda1", "lambda2", "k1", "k2", "gamma_m", "gamma_w", "m_hat0", "phi"):
            _require(getattr(self, name) > 0, f"{path}.{name}", f"must be > 0, got {getattr(self, name)}")
        _require(0 < self.rho < 1, f"{path}.rho", f"must lie in (0, 1), got {self.rho}")
        _require(
            0 < self.m_min < self.m_max, f"{path}.m_min", f"need 0 < m_min < m_max, got {self.m_min}, {self.m_max}"
        )
        _require(
            self.m_min <= self.m_hat0 <= self.m_max,
            f"{path}.m_hat0",
            f"must lie in [m_min, m_max] = [{self.m_min}, {self.m_max}], got {self.m_hat0}",
        )
        _require(
            1 <= self.nn.centres <= MAX_NN_CENTRES,
            f"{path}.nn.centres",
            f"must lie in 1..{MAX_NN_CENTRES} (each centre costs every controller work at every step), "
            f"got {self.nn.centres}",
        )
        _require(self.nn.width > 0, f"{path}.nn.width", f"must be > 0, got {self.nn.width}")
        _require(self.nn.span > 0, f"{path}.nn.span", f"must be > 0, got {self.nn.span}")


#: PX4 SITL's UDP ports (../shared/PX4-NOTES.md section 1): vehicle i sends to API_PORT + i
#: from LOCAL_PORT + i; the GCS link is GCS_PORT from GCS_LOCAL_PORT + i
PX4_API_PORT, PX4_LOCAL_PORT, PX4_GCS_PORT, PX4_GCS_LOCAL_PORT = 14540, 14580, 14550, 18570


@dataclass(frozen=True)
class SitlSpec:
    """Vehicle endpoints (system id i+1, component 1; docs/sitl.md).

    ``ports = "px4"`` (default, as PX4 SITL): vehicle ``i`` binds ``host:local_port + i`` and
    sends its API link to ``remote_host:api_port + i`` (vehicles ``i > 9`` share ``api_port +
    9``, as PX4) and, with ``gcs``, its GCS link to ``remote_host:gcs_port`` (from ``gcs_local_port
    + i``), answering whoever talks back. ``ports = "bind"``: vehicle ``i`` listens on
    ``host:base_port + i`` and answers every peer that writes to it (what ``fomuav run`` uses,
    on a port block of its own). ``home`` is (lat deg, lon deg, alt m AMSL) of the local origin;
    ``peer_timeout`` s before a silent client is dropped; ``signing_key`` hex (empty = off).
    ``lockstep_timeout``: in lockstep, simulated time stands still while a vehicle waits, so its
    failsafe fires after this many seconds of wall clock without the setpoint of the current step
    (longer than ``vehicle.setpoint_timeout``: a loaded machine can stall a process for a second).
    ``ground``: a ground plane at height ``ground_z`` m (NEU z) that vehicles rest on.
    ``start``: when simulated time starts: ``boot`` (at once, as PX4), ``armed`` (once every
    vehicle of the process is armed: what co-simulation runs need) or ``auto`` (``armed`` for
    the lockstep clock, ``boot`` for real time).
    ``insecure``: ``fomuav run`` signs every link with a fresh per-run key unless this is true (or
    ``signing_key`` gives a fixed key); ``max_peers``: live MAVLink peers a vehicle serves at most."""

    host: str = "127.0.0.1"
    base_port: int = PX4_API_PORT
    transport: Literal["udp"] = "udp"
    ports: PortsKind = "px4"
    remote_host: str = "127.0.0.1"
    api_port: int = PX4_API_PORT
    local_port: int = PX4_LOCAL_PORT
    gcs: bool = True
    gcs_port: int = PX4_GCS_PORT
    gcs_local_port: int = PX4_GCS_LOCAL_PORT
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    peer_timeout: float = 5.0
    signing_key: str = ""
    out: tuple[str, ...] = ()
    lockstep_timeout: float = 5.0
    ground: bool = True
    ground_z: float = 0.0
    start: StartKind = "auto"
    insecure: bool = False
    max_peers: int = 16

    def _check(self, path: str) -> None:
        lat, lon, alt = self.home
        _require(-90 <= lat <= 90, f"{path}.home", f"latitude must lie in [-90, 90] deg, got {lat}")
        _require(-180 <= lon <= 180, f"{path}.home", f"longitude must lie in [-180, 180] deg, got {lon}")
        _require(-500 <= alt <= 10_000, f"{path}.home", f"altitude must lie in [-500, 10000] m AMSL, got {alt}")
        _require(
            0 < self.peer_timeout <= 3600, f"{path}.peer_timeout", f"must lie in (0, 3600] s, got {self.peer_timeout}"
        )
        _require(1 <= self.max_peers <= 4096, f"{path}.max_peers", f"must lie in 1..4096, got {self.max_peers}")
        _require(not (self.insecure and self.signing_key), f"{path}.insecure", "cannot be true with a signing_key set")
        _require(self.lockstep_timeout > 0, f"{path}.lockstep_timeout", f"must be > 0 s, got {self.lockstep_timeout}")
        for name in ("base_port", "api_port", "local_port", "gcs_port", "gcs_local_port"):
            port = getattr(self, name)
            _require(1 <= port <= 65535, f"{path}.{name}", f"must be a UDP port, got {port}")
        _require(math.isfinite(self.ground_z), f"{path}.ground_z", f"must be finite, got {self.ground_z}")
        if self.signing_key:
            try:
                key = bytes.fromhex(self.signing_key)
            except ValueError:
                raise ScenarioError(f"{path}.signing_key", "must be hex") from None
            _require(len(key) == 32, f"{path}.signing_key", f"must be 32 bytes (64 hex digits), got {len(key)} bytes")


@dataclass(frozen=True)
class AutopilotSpec:
    """The vehicles' onboard autopilot (docs/autopilot.md): gains of its tracking law default to
    the controller's (``controller.lambda1`` ...) with the ``switching`` term and ``phi`` given
    here; reference speed limits ``xy_speed``, ``up_speed``, ``down_speed`` m/s; ``land_speed``
    m/s; ``takeoff_alt`` m above the take-off point (PX4 MIS_TAKEOFF_ALT); ``rtl_alt`` m above
    home (PX4 RTL_RETURN_ALT); ``acceptance_radius`` m (waypoints, take-off); ``disarm_land`` s
    landed before the auto-disarm (PX4 COM_DISARM_LAND), ``disarm_preflight`` s armed on the
    ground without taking off (COM_DISARM_PRFLT); ``landed_time`` s of ground contact before
    the vehicle counts as landed."""

    switching: SwitchingKind = "boundary"
    phi: float = 0.05
    xy_speed: float = 2.0
    up_speed: float = 1.0
    down_speed: float = 1.0
    land_speed: float = 0.7
    takeoff_alt: float = 2.5
    rtl_alt: float = 10.0
    acceptance_radius: float = 0.3
    disarm_land: float = 2.0
    disarm_preflight: float = 10.0
    landed_time: float = 0.5

    def _check(self, path: str) -> None:
        for name in ("phi", "xy_speed", "up_speed", "down_speed", "land_speed", "takeoff_alt", "acceptance_radius"):
            _require(getattr(self, name) > 0, f"{path}.{name}", f"must be > 0, got {getattr(self, name)}")
        for name in ("rtl_alt", "disarm_land", "disarm_preflight", "landed_time"):
            _require(getattr(self, name) >= 0, f"{path}.{name}", f"must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class ZenohSpec:
    """Zenoh sessions: ``run`` names the key space ``fomuav/<run>/...``; ``topology`` ``mesh``
    (peers on explicit loopback endpoints, full mesh) or ``router`` (a Python router process);
    ``host``/``base_port``: process ``p`` listens on ``tcp/host:base_port + p``."""

    run: str = "default"
    topology: ZenohTopology = "mesh"
    host: str = "127.0.0.1"
    base_port: int = 17450
    multicast_scouting: bool = False

    def _check(self, path: str) -> None:
        _require(
            bool(_KEY_CHUNK.fullmatch(self.run)),
            f"{path}.run",
            f"must be a zenoh key chunk (letters, digits, '_', '-', '.'), got {self.run!r}",
        )


@dataclass(frozen=True)
class RunSpec:
    """Distributed-run policy: ``on_process_loss`` abort or continue; ``vehicle_processes`` one
    emulator for all vehicles, one per vehicle, or N emulator processes (the followers in N
    contiguous groups by id); ``start_timeout`` s for every process to be alive;
    ``followers_per_process`` K follower controllers hosted by one process (vectorised, the same
    numbers; lockstep clock only when K > 1)."""

    on_process_loss: ProcessLossPolicy = "abort"
    vehicle_processes: VehicleProcesses | int = "one"
    start_timeout: float = 30.0
    followers_per_process: int = 1

    def vehicle_groups(self, follower_ids: tuple[int, ...]) -> list[tuple[int, ...]]:
        """The followers of each emulator process, in id order (contiguous, sizes differ by <= 1)."""
        ids = list(follower_ids)
        vp = self.vehicle_processes
        n = 1 if vp == "one" else len(ids) if vp == "per-uav" else min(int(vp), len(ids))
        size, extra = divmod(len(ids), n)
        groups, start = [], 0
        for g in range(n):
            end = start + size + (g < extra)
            groups.append(tuple(ids[start:end]))
            start = end
        return groups

    def _check(self, path: str) -> None:
        vp = self.vehicle_processes
        _require(
            not isinstance(vp, int) or (vp >= 1 and not isinstance(vp, bool)),
            f"{path}.vehicle_processes",
            f"must be 'one', 'per-uav' or a number of processes >= 1, got {vp!r}",
        )
        k = self.followers_per_process
        _require(
            isinstance(k, int) and not isinstance(k, bool) and k >= 1,
            f"{path}.followers_per_process",
            f"must be an integer >= 1, got {k!r}",
        )
        _require(
            0 < self.start_timeout <= 3600,
            f"{path}.start_timeout",
            f"must lie in (0, 3600] s, got {self.start_timeout}",
        )


@dataclass(frozen=True)
class PlantFMUSpec:
    """``[plant.fmu]``: how a plant FMU given by ``--plant fmu:PATH`` is matched. ``map``: our
    name -> its variable name, or a table ``{ name, scale }`` (ours = scale * theirs), the
    ``[plant.fmu.map]`` table (fmu/mapping.py; ``--fmu-map FILE`` replaces it, and it replaces
    a sidecar ``<stem>.map.toml``); checked against the FMU when the plant opens."""

    map: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class PlantSpec:
    """``[plant]``: settings of the vehicles' plant (``fmu``: a swapped plant FMU's mapping)."""

    fmu: PlantFMUSpec = PlantFMUSpec()


@dataclass(frozen=True)
class Scenario:
    """A whole run. Followers and leaders are in id order; every follower's ``vehicle`` is resolved
    (the default vehicle merged with its override)."""

    name: str
    description: str = ""
    model: ModelSpec = ModelSpec()
    clock: ClockSpec = ClockSpec()
    numerics: NumericsSpec = NumericsSpec()
    vehicle: VehicleSpec = VehicleSpec()
    followers: tuple[FollowerSpec, ...] = ()
    leaders: tuple[LeaderSpec, ...] = ()
    network: NetworkSpec = NetworkSpec()
    controller: ControllerSpec = ControllerSpec()
    sitl: SitlSpec = SitlSpec()
    autopilot: AutopilotSpec = AutopilotSpec()
    zenoh: ZenohSpec = ZenohSpec()
    run: RunSpec = RunSpec()
    plant: PlantSpec = PlantSpec()

    @property
    def follower_ids(self) -> tuple[int, ...]:
        return tuple(f.id for f in self.followers)

    @property
    def leader_ids(self) -> tuple[int, ...]:
        return tuple(ld.id for ld in self.leaders)

    def follower(self, vid: int) -> FollowerSpec:
        """The follower with global id ``vid`` (ConfigError-compatible ScenarioError if absent)."""
        for f in self.followers:
            if f.id == vid:
                return f
        raise ScenarioError("followers", f"no follower with id {vid} (followers are {list(self.follower_ids)})")

    def vehicle_of(self, vid: int) -> VehicleSpec:
        """The resolved vehicle spec of follower ``vid``."""
        v = self.follower(vid).vehicle
        assert v is not None  # resolved at load
        return v


# --------------------------------------------------------------------------- parsing


def _require(cond: bool, path: str, message: str) -> None:
    if not cond:
        raise ScenarioError(path, message)


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in get_args(tp))
    if origin is tuple:
        return "array"
    if dataclasses.is_dataclass(tp):
        return "table"
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, path: str) -> Any:
    """Convert a TOML value to type ``tp`` or raise ScenarioError naming ``path``."""
    origin = get_origin(tp)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        if len(args) == 1:
            return _convert(value, args[0], path)
        problems = []
        for a in args:  # the first alternative that takes the value
            try:
                return _convert(value, a, path)
            except ScenarioError as exc:
                problems.append(exc.message)
        raise ScenarioError(path, " or ".join(problems))
    if tp is type(None):
        return None
    if origin is dict:  # a free table (e.g. [plant.fmu.map]): str keys; str or table values
        if not isinstance(value, dict):
            raise ScenarioError(path, f"must be a table, got {type(value).__name__} {value!r}")
        for key, item in value.items():
            if not isinstance(item, (str, dict)):
                raise ScenarioError(f"{path}.{key}", f"must be a name (string) or a table, got {item!r}")
        return dict(value)
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise ScenarioError(path, f"must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(path, f"must be an array, got {type(value).__name__} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(path, f"must have {len(args)} entries, got {len(value)}")
        return tuple(_convert(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ScenarioError(path, f"must be a table, got {type(value).__name__} {value!r}")
        return _build(tp, value, path)
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(path, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(path, f"must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(path, f"must be a number, got {type(value).__name__} {value!r}")
        f = float(value)
        if not math.isfinite(f):
            raise ScenarioError(path, f"must be finite, got {value!r}")
        return f
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(path, f"must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported schema type {tp!r} at {path}")  # a bug in the schema, not user input


@functools.cache
def _schema_hints(cls: type) -> dict[str, Any]:
    # the schema's string annotations, resolved once per class (a load builds ~180 tables)
    return get_type_hints(cls)


def _build(cls: type, data: dict, path: str) -> Any:
    hints = _schema_hints(cls)
    known = {f.name: f for f in fields(cls)}
    # TOML cannot say "from"; links use sender/receiver but accept from/to as aliases.
    if cls is LinkSpec:
        data = dict(data)
        for alias, name in (("from", "sender"), ("to", "receiver")):
            if alias in data:
                if name in data:
                    raise ScenarioError(f"{path}.{alias}", f"give either {alias!r} or {name!r}, not both")
                data[name] = data.pop(alias)
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ScenarioError(
            _join(path, unknown[0]),
            f"unknown field (known fields of {_join(path, '') or 'the scenario'}: {', '.join(sorted(known))})",
        )
    kwargs = {}
    for name, f in known.items():
        sub = _join(path, name)
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], sub)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(sub, f"missing required field ({_type_name(hints[name])})")
    try:
        obj = cls(**kwargs)
    except TypeError as exc:  # pragma: no cover - guarded above
        raise ScenarioError(path, str(exc)) from None
    check = getattr(obj, "_check", None)
    if check is not None:
        check(path or cls.__name__.lower())
    return obj


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path and name else (path or name)


def _merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for k, v in override.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def parse_scenario(data: dict) -> Scenario:
    """Validate a mapping (as read from TOML) into a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError("", "a scenario must be a table")
    data = dict(data)
    vehicle_raw = data.get("vehicle", {})
    if not isinstance(vehicle_raw, dict):
        raise ScenarioError("vehicle", "must be a table")
    followers_raw = data.get("followers", [])
    if not isinstance(followers_raw, list):
        raise ScenarioError("followers", "must be an array of tables ([[followers]])")
    resolved = []
    for i, f in enumerate(followers_raw):
        if not isinstance(f, dict):
            raise ScenarioError(f"followers[{i}]", "must be a table")
        f = dict(f)
        override = f.get("vehicle", {})
        if not isinstance(override, dict):
            raise ScenarioError(f"followers[{i}].vehicle", "must be a table")
        f["vehicle"] = _merge(vehicle_raw, override)
        resolved.append(f)
    data["followers"] = resolved
    sc = _build(Scenario, data, "")
    _check_scenario(sc)
    return sc


def _check_scenario(sc: Scenario) -> None:
    sc.model._check("model")
    _require(len(sc.followers) >= 1, "followers", "a scenario needs at least one follower")
    _require(len(sc.leaders) >= 1, "leaders", "a scenario needs at least one leader")
    ids = [f.id for f in sc.followers] + [ld.id for ld in sc.leaders]
    _require(
        ids == list(range(len(ids))),
        "followers",
        f"ids must be 0..N-1 with followers first, then leaders; got followers {list(sc.follower_ids)}, leaders {list(sc.leader_ids)}",
    )
    _require(
        len(sc.followers) <= MAX_FOLLOWERS,
        "followers",
        f"at most {MAX_FOLLOWERS} followers (MAVLink system ids), got {len(sc.followers)}",
    )
    _require(sc.network.delay >= 0, "network.delay", f"must be >= 0 s, got {sc.network.delay}")
    fset, allset = set(sc.follower_ids), set(ids)
    seen = set()
    for i, link in enumerate(sc.network.links):
        p = f"network.links[{i}]"
        _require(link.receiver in fset, f"{p}.receiver", f"must be a follower id {sorted(fset)}, got {link.receiver}")
        _require(link.sender in allset, f"{p}.sender", f"must be a vehicle id 0..{len(ids) - 1}, got {link.sender}")
        _require(link.sender != link.receiver, f"{p}.sender", "a follower cannot listen to itself")
        _require(link.weight > 0, f"{p}.weight", f"must be > 0, got {link.weight}")
        _require(sc.network.link_delay(link) >= 0, f"{p}.delay", "must be >= 0 s")
        _require(
            sc.network.link_delay(link) <= sc.clock.duration,
            f"{p}.delay" if link.delay >= 0 else "network.delay",
            f"{sc.network.link_delay(link)} s is longer than the run (clock.duration = {sc.clock.duration} s)",
        )
        _require((link.sender, link.receiver) not in seen, p, f"duplicate link {link.sender} -> {link.receiver}")
        seen.add((link.sender, link.receiver))
    for i, f in enumerate(sc.followers):
        assert f.vehicle is not None
        f.vehicle._check(f"followers[{i}].vehicle")
        weight = f.vehicle.max_mass * sc.model.g
        _require(
            f.vehicle.max_thrust > weight,
            f"followers[{i}].vehicle.max_thrust",
            f"{f.vehicle.max_thrust} N cannot lift the heaviest total mass {f.vehicle.max_mass:g} kg "
            f"(weight {weight:.4g} N): nothing could fly",
        )
    if sc.numerics.memory == "soe":
        _require(
            sc.numerics.horizon(sc.clock) > N_NEAR * sc.clock.dt,
            "clock.duration" if sc.numerics.soe_horizon == 0 else "numerics.soe_horizon",
            f"must be > {N_NEAR * sc.clock.dt:g} s with memory 'soe' (the kernel's exact near field is "
            f"{N_NEAR} steps of {sc.clock.dt} s); got {sc.numerics.horizon(sc.clock)} s (or use memory 'full')",
        )
    base = sc.sitl.base_port
    _require(
        base + max(sc.follower_ids) <= 65535,
        "sitl.base_port",
        f"{base} + vehicle id {max(sc.follower_ids)} = {base + max(sc.follower_ids)} is not a UDP port (max 65535)",
    )
    n_proc = len(ids) + 1  # every UAV process and the launcher's monitor/router
    _require(
        1 <= sc.zenoh.base_port and sc.zenoh.base_port + n_proc - 1 <= 65535,
        "zenoh.base_port",
        f"{sc.zenoh.base_port} .. {sc.zenoh.base_port + n_proc - 1} ({n_proc} processes) are not all TCP ports",
    )
    for i, ld in enumerate(sc.leaders):
        ld.trajectory._check(f"leaders[{i}].trajectory")
    sc.run._check("run")
    _require(
        sc.run.followers_per_process == 1 or sc.clock.mode == "lockstep",
        "run.followers_per_process",
        f"{sc.run.followers_per_process} followers a process needs clock.mode = 'lockstep' (the realtime clock "
        "runs one follower a process)",
    )


def load_scenario(source: str | Path | None = None) -> Scenario:
    """Load a scenario from a TOML file path or a built-in name (``example1``, ``example2``;
    ``None`` is ``example2``). Errors name the file and the field."""
    path = _resolve(source)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ScenarioError("", f"scenario file not found: {path}") from None
    except OSError as exc:
        raise ScenarioError("", f"cannot read scenario file {path}: {exc}") from None
    if len(raw) > MAX_SCENARIO_BYTES:
        raise ScenarioError("", f"{path}: {len(raw)} bytes, more than a scenario file can be ({MAX_SCENARIO_BYTES})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ScenarioError("", f"{path}: not UTF-8 (TOML must be): byte {exc.start} (line {line})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("", f"{path}: not valid TOML: {exc}") from None
    try:
        return parse_scenario(data)
    except ScenarioError as exc:
        raise ScenarioError(exc.path, f"{exc.message} (in {path})") from None


def builtin_scenario(name: str) -> Path:
    """Path of a built-in scenario file."""
    if name not in BUILTIN_SCENARIOS:
        raise ScenarioError("", f"unknown built-in scenario {name!r} (built-in: {', '.join(BUILTIN_SCENARIOS)})")
    return BUILTIN_DIR / f"{name}.toml"


def _resolve(source: str | Path | None) -> Path:
    if source is None:
        return builtin_scenario("example2")
    if isinstance(source, str) and source in BUILTIN_SCENARIOS and not Path(source).exists():
        return builtin_scenario(source)
    return Path(source)


# --------------------------------------------------------------------------- output / overrides


def scenario_to_dict(sc: Scenario) -> dict:
    """The resolved scenario as plain TOML-compatible data (round-trips through parse_scenario)."""

    def conv(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {f.name: conv(getattr(obj, f.name)) for f in fields(obj) if getattr(obj, f.name) is not None}
        if isinstance(obj, tuple):
            return [conv(v) for v in obj]
        return obj

    return conv(sc)


def dump_scenario_toml(sc: Scenario) -> str:
    """The resolved scenario as TOML text."""
    import tomli_w

    return tomli_w.dumps(scenario_to_dict(sc))


def apply_overrides(
    sc: Scenario,
    *,
    controller: str | None = None,
    duration: float | None = None,
    dt: float | None = None,
    switching: str | None = None,
    delay: float | None = None,
    clock: str | None = None,
    memory: str | None = None,
) -> Scenario:
    """Apply command-line overrides (after the file), re-validating the result."""
    data = scenario_to_dict(sc)
    for key, section, name in (
        (controller, "controller", "kind"),
        (switching, "controller", "switching"),
        (duration, "clock", "duration"),
        (dt, "clock", "dt"),
        (clock, "clock", "mode"),
        (memory, "numerics", "memory"),
        (delay, "network", "delay"),
    ):
        if key is not None:
            data.setdefault(section, {})[name] = key
    if delay is not None:  # an explicit network delay applies to every link
        for link in data.get("network", {}).get("links", []):
            link["delay"] = -1.0
    # followers carry their resolved vehicle; re-parse from the resolved form
    return parse_scenario(data)


def with_changes(sc: Scenario, **changes: Any) -> Scenario:
    """``dataclasses.replace`` for scenarios, validated again."""
    return parse_scenario(scenario_to_dict(replace(sc, **changes)))
