"""The plant emulator: one process hosting one or several vehicles stepped together.

One vectorised plant (anything with the :class:`fomuav_link.model.plant.Plant` contract: the
core's ``FractionalPlant`` or ``fomuav_link.fmu.plant.FMUPlant``) carries every vehicle of the
process; each vehicle has its own MAVLink endpoint (:class:`.vehicle.VehicleEndpoint`). A single
``select`` loop serves all sockets (never busy-waits); the clock object (:mod:`.clock`,
``lockstep`` or ``realtime``) decides when to step (docs/ARCHITECTURE.md, "Lockstep protocol").
At ``k = steps`` the vehicles stop stepping and keep answering (``steps = 0``: no end, a
standalone vehicle lives until SIGINT/SIGTERM). With ``start = "armed"`` time does not advance
before every vehicle of the process has been armed once (co-simulation: the vehicles boot in
OFFBOARD and wait for their controllers; in real time also until each has its first setpoint,
or the setpoint timeout has passed); with ``start = "boot"`` it runs from boot (PX4 SITL:
the vehicles boot in HOLD and rest on the ground). A disarmed vehicle is stepped with zero
thrust.

Ground (``ground_z``, python plant): :class:`.ground.Ground` puts a vehicle that ends a step
below the plane back on it at rest (its fractional memory restarts there); such a vehicle is in
``contact`` for the landed detection.

Outputs (``log_dir``): one ``vehicle_<i>.tlog`` per vehicle (every frame in and out; timestamps
from the clock: lockstep logs are :data:`~fomuav_link.transport.tlog.LOCKSTEP_EPOCH_US` +
simulated time), and at the end or on SIGINT/SIGTERM ``vehicle_<i>.npz`` and
``vehicle_<i>_summary.json`` (:mod:`.recorder`).
"""

from __future__ import annotations

import enum
import gc
import math
import select
import signal
import socket
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fomuav_link.errors import ConfigError, FMUError, NumericalError, OutputError
from fomuav_link.kinds import PORTS_KINDS, START_KINDS
from fomuav_link.model.plant import Plant
from fomuav_link.scenario import PX4_API_PORT, PX4_GCS_PORT, PX4_LOCAL_PORT, Scenario
from fomuav_link.timebase import lockstep_dt_problem
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.px4_modes import Mode
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US, TlogWriter

from .clock import CLOCK_KINDS, Clock, lag_summary, make_clock
from .ground import Ground
from .recorder import Recorder
from .telemetry import WIRE_RANGE_M, VehicleSnapshot
from .vehicle import VehicleEndpoint, VehicleParams
from .vehicle_params import PlantAccess

__all__ = ["EmulatorConfig", "ExitStatus", "EmulatorResult", "Emulator"]


@dataclass(frozen=True)
class EmulatorConfig:
    """Everything one emulator process needs.

    ``vehicle_ids`` global follower ids hosted here; ``ports`` ``px4`` (vehicle ``i`` binds
    ``host:local_port + i`` and sends to ``remote_host:api_port + i`` -- ``api_port + 9`` for
    ``i > 9``, as PX4 -- and, with ``gcs``, to ``remote_host:gcs_port``) or ``bind`` (vehicle
    ``i`` binds ``host:base_port + i`` and answers whoever writes); ``clock`` ``lockstep`` |
    ``realtime``; ``steps`` control steps to run (0: until stopped); ``start`` ``boot`` |
    ``armed`` (see the module docstring); ``outs`` extra (host, port) destinations that get
    telemetry unprompted; ``signing_key`` 32 bytes or None; ``resend_interval`` s between
    re-sends of a waiting step's telemetry.
    """

    scenario: Scenario
    vehicle_ids: tuple[int, ...]
    log_dir: Path
    host: str = "127.0.0.1"
    base_port: int = PX4_API_PORT
    clock: str = "lockstep"
    steps: int = 0
    outs: tuple[tuple[str, int], ...] = ()
    signing_key: bytes | None = None
    resend_interval: float = 0.2
    ports: str = "bind"
    remote_host: str = "127.0.0.1"
    api_port: int = PX4_API_PORT
    local_port: int = PX4_LOCAL_PORT
    gcs: bool = False
    gcs_port: int = PX4_GCS_PORT
    start: str = "armed"

    def bind_of(self, vid: int) -> tuple[str, int]:
        """Where vehicle ``vid`` binds."""
        return (self.host, (self.local_port if self.ports == "px4" else self.base_port) + vid)

    def remotes_of(self, vid: int) -> tuple[tuple[str, int], ...]:
        """Where vehicle ``vid`` sends unprompted (PX4 ports: its API and GCS links; ``outs``)."""
        out = list(self.outs)
        if self.ports == "px4":
            out.append((self.remote_host, self.api_port + min(vid, 9)))
            if self.gcs:
                out.append((self.remote_host, self.gcs_port))
        return tuple(dict.fromkeys(out))

    def check(self) -> None:
        """Raise ConfigError naming the offending field."""
        if not self.vehicle_ids:
            raise ConfigError("vehicle_ids: need at least one vehicle id")
        if self.clock not in CLOCK_KINDS:
            raise ConfigError(f"clock: must be one of {CLOCK_KINDS}, got {self.clock!r}")
        if self.steps < 0:
            raise ConfigError(f"steps: must be >= 0 (0: until stopped), got {self.steps}")
        if self.ports not in PORTS_KINDS:
            raise ConfigError(f"ports: must be one of {PORTS_KINDS}, got {self.ports!r}")
        if self.start not in START_KINDS[1:]:
            raise ConfigError(f"start: must be one of {START_KINDS[1:]}, got {self.start!r}")
        problem = lockstep_dt_problem(self.scenario.clock.dt) if self.clock == "lockstep" else None
        if problem:
            raise ConfigError(f"clock.dt: {problem}")
        for vid in self.vehicle_ids:
            self.scenario.follower(vid)
            if not 0 < self.bind_of(vid)[1] < 65536:
                raise ConfigError(
                    f"{'local_port' if self.ports == 'px4' else 'base_port'}: + vehicle id {vid} is not a UDP port"
                )


class ExitStatus(enum.Enum):
    """Why :meth:`Emulator.run` returned."""

    STOPPED = "stopped"  # SIGINT/SIGTERM (or stop()) -- the normal end
    DIVERGED = "diverged"  # the plant reported a non-finite state
    FAILED = "failed"  # the plant reported an error (e.g. the FMU's doStep); message has its log
    IO_ERROR = "io_error"  # a log could not be written (full disk, read-only): stopped, logs cut clean


@dataclass(frozen=True)
class EmulatorResult:
    """``status``, ``steps_done``, the realtime clock's ``late_steps``/``deadline_misses``, and
    for ``io_error`` the OutputError (``error``)."""

    status: ExitStatus
    steps_done: int
    late_steps: int
    deadline_misses: int
    message: str = ""
    error: OutputError | None = None


class Emulator:
    """Runs the vehicles of ``config`` on ``plant`` (already constructed, not yet reset)."""

    def __init__(self, config: EmulatorConfig, plant: Plant):
        config.check()
        self.cfg = config
        self.plant = plant
        sc = config.scenario
        self.dt = sc.clock.dt
        self.lockstep = config.clock == "lockstep"
        self.k = 0
        self.status, self.status_message = ExitStatus.STOPPED, ""  # as far as known (summaries)
        self._stop = False
        self._all_armed_at: float | None = None  # wall time at which every vehicle was armed
        self.vehicles: list[VehicleEndpoint] = []
        self.ground_z = sc.sitl.ground_z if sc.sitl.ground else None
        if self.ground_z is not None and not hasattr(plant, "restart"):
            print("fomuav sitl: this plant cannot restart a vehicle at rest: no ground contact", flush=True)
            self.ground_z = None
        self.param_events: list[tuple[int, int, str, float]] = []  # (k, vehicle id, name, value)
        boot = Mode.OFFBOARD if config.start == "armed" else Mode.HOLD
        for row, vid in enumerate(config.vehicle_ids):
            veh = sc.vehicle_of(vid)
            params = VehicleParams(
                vehicle_id=vid,
                m_u=veh.m_u,
                g=sc.model.g,
                max_thrust=veh.max_thrust,
                dt=self.dt,
                home=sc.sitl.home,
                epoch_us=LOCKSTEP_EPOCH_US,
                lockstep=self.lockstep,
                alpha=sc.model.alpha,
                boot_mode=boot,
                offboard_timeout=veh.setpoint_timeout,
                ground_z=self.ground_z,
                autopilot=sc.autopilot,
                controller=sc.controller,
            )
            ep = MavlinkEndpoint(
                params.system_id,
                1,
                bind=config.bind_of(vid),
                remotes=config.remotes_of(vid),
                peer_timeout=sc.sitl.peer_timeout,
                max_peers=sc.sitl.max_peers,
                signing_state=Path(config.log_dir) / f".vehicle_{vid}_signing.json",
                signing_key=config.signing_key,
                tlog=TlogWriter(Path(config.log_dir) / f"vehicle_{vid}.tlog"),
                clock_us=self._clock_us,
            )
            vehicle = VehicleEndpoint(params, ep, self._plant_access(row))
            vehicle.on_param_set = lambda name, value, vid=vid: self.param_events.append((self.k, vid, name, value))
            self.vehicles.append(vehicle)
        # lockstep: simulated time stands still while a vehicle waits, so the failsafe needs a
        # wall-clock timeout, longer than setpoint_timeout (a loaded machine stalls processes)
        timeouts = [
            sc.sitl.lockstep_timeout if self.lockstep else sc.vehicle_of(vid).setpoint_timeout
            for vid in config.vehicle_ids
        ]
        self.clock: Clock = make_clock(config.clock, self.dt, timeouts)
        self.recorder = Recorder(len(self.vehicles), config.steps, self.dt)
        self._steps = config.steps if config.steps > 0 else math.inf
        self.ground = Ground(self.ground_z, len(self.vehicles), self.dt)

    def _plant_access(self, row: int) -> PlantAccess | None:
        """Live plant parameters of process row ``row`` (the FMU plant refuses: its parameters
        are fixed at instantiation)."""
        plant = self.plant
        if not hasattr(plant, "set_parameter"):
            return None

        return PlantAccess(
            get=lambda name, axis: plant.parameter(row, name, axis),
            set=lambda name, axis, value: plant.set_parameter(row, name, value, axis),
        )

    # ----------------------------------------------------------------- clocks

    def _clock_us(self) -> int:
        return self.clock.stamp_us(self.k)

    def stop(self) -> None:
        """Ask the loop to end (safe from a signal handler)."""
        self._stop = True

    # ----------------------------------------------------------------- main loop

    def run(self, install_signals: bool = True) -> EmulatorResult:
        """Open the endpoints, serve and step until stopped; always writes the logs."""
        status, message, error = ExitStatus.STOPPED, "", None
        with ExitStack() as stack:
            for link in self.vehicles:
                stack.enter_context(link.ep)
            wake_r, wake_w = socket.socketpair()
            stack.callback(wake_r.close)
            stack.callback(wake_w.close)
            wake_r.setblocking(False)
            wake_w.setblocking(False)
            if install_signals:
                self._install_signals(stack, wake_w)
            try:
                self._loop(wake_r)
            except NumericalError as exc:
                status, message = ExitStatus.DIVERGED, str(exc)
                try:
                    for link in self.vehicles:
                        link.status(2, "plant diverged; stopped")
                except OutputError as io:
                    status, message, error = ExitStatus.IO_ERROR, f"{io} (after: {exc})", io
            except FMUError as exc:
                status, message = ExitStatus.FAILED, f"at step {self.k}: {exc}"
                for link in self.vehicles:
                    link.status(2, "plant FMU failed; stopped")
            except OutputError as exc:  # every writer stops; the tlogs are cut at a record boundary
                status, message, error = ExitStatus.IO_ERROR, str(exc), exc
            finally:
                self.status, self.status_message = status, message
                try:
                    self.write_outputs()
                except OutputError as exc:
                    if status is not ExitStatus.IO_ERROR:
                        status, message, error = ExitStatus.IO_ERROR, str(exc), exc
                close = getattr(self.plant, "close", None)
                if close is not None:
                    close()
        return EmulatorResult(status, self.k, self.clock.late_steps, self.clock.deadline_misses, message, error)

    def _install_signals(self, stack: ExitStack, wake_w: socket.socket) -> None:
        def handler(signum, frame):
            self.stop()

        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.signal(sig, handler)
            stack.callback(signal.signal, sig, old)
        old_fd = signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False)
        stack.callback(signal.set_wakeup_fd, old_fd)

    def _snapshot(self, row: int, out, k: int, u_applied) -> VehicleSnapshot:
        link = self.vehicles[row]
        return VehicleSnapshot(
            k=k,
            time_boot_ms=link.time_boot_ms(k),
            x=out.x[row],
            v=out.v[row],
            m_true=float(out.m_true[row]),
            u_applied=u_applied[row],
            armed=link.armed,
            failsafe=link.failsafe,
            xdot=self.ground.xdot[row],
            contact=bool(self.ground.contact[row]),
        )

    def _check_range(self, out) -> None:
        """NumericalError (the run ends ``diverged``) when a vehicle left what telemetry can carry."""
        far = np.max(np.abs(out.x), axis=1)
        if not np.all(far <= WIRE_RANGE_M):  # NaN too
            row = int(np.argmax(~(far <= WIRE_RANGE_M)))
            raise NumericalError(
                f"vehicle {self.vehicles[row].p.vehicle_id} left the range telemetry can carry at step {self.k}: "
                f"|x| = {far[row]:.4g} m > {WIRE_RANGE_M:g} m"
            )

    def _enter_step(self, out, now: float) -> None:
        self._check_range(out)
        for row, vehicle in enumerate(self.vehicles):
            vehicle.begin_step(self._snapshot(row, out, self.k, out.u_applied))
        self._last_send = now

    def _loop(self, wake_r: socket.socket) -> None:
        out = self.plant.reset()
        self.ground.reset(out)
        self.recorder.initial(out)
        now = time.monotonic()
        self._enter_step(out, now)
        clock, vehicles, steps = self.clock, self.vehicles, self.cfg.steps
        fds = {v.ep.fileno(): v for v in vehicles}
        readers = [wake_r, *[v.ep._require() for v in vehicles]]
        started = False
        next_housekeeping = now
        resend = self.cfg.resend_interval
        steps = self._steps
        gc.freeze()  # start-up objects out of the collector's sight: no long collections mid-run
        if self.cfg.start == "boot":
            started = True
            clock.start(now)
        while not self._stop:
            deadline = min(self._last_send + resend, next_housekeeping)
            if started and self.k < steps:
                deadline = min(deadline, clock.wake_at(self.k, vehicles))
            ready, _, _ = select.select(readers, [], [], max(0.0, deadline - time.monotonic()))
            now = time.monotonic()
            for sock in ready:
                if sock is wake_r:
                    try:
                        wake_r.recv(4096)
                    except BlockingIOError:
                        pass
                    continue
                vehicle = fds[sock.fileno()]
                vehicle.handle(vehicle.ep.receive(now=now), self.k, finished=self.k >= steps)
            if self._stop:
                break
            if now >= next_housekeeping:
                for vehicle in vehicles:
                    vehicle.housekeeping(now)
                next_housekeeping = now + 0.25
            if not started and self._may_start(now):
                started = True
                clock.start(now)
                for vehicle in vehicles:
                    vehicle.latest_k = self.k
            stepped = False
            if started and self.k < steps and clock.ready(self.k, vehicles, now):
                out = self._step()
                clock.stepped(now)
                self._enter_step(out, now)
                stepped = True
                if self.k == steps:
                    self.write_outputs()
            if not stepped and now - self._last_send >= resend:
                for vehicle in vehicles:
                    vehicle.send_telemetry(full=True)
                self._last_send = now

    def _may_start(self, now: float) -> bool:
        """``start = "armed"``: whether time may begin. Lockstep: once every vehicle has been
        armed (the barrier then waits for each step's setpoints). Real time: once every vehicle is
        armed and has its first setpoint, so that the controllers' start-up (first samples from
        their neighbours, first calls) is not charged to the first steps as misses; after the
        setpoint timeout without one, time begins anyway (that vehicle will go to failsafe)."""
        vehicles = self.vehicles
        if not vehicles or not all(v.armed for v in vehicles):
            return False
        if self.clock.lockstep:
            return True
        if self._all_armed_at is None:
            self._all_armed_at = now
        waited = now - self._all_armed_at
        return all(v.latest is not None for v in vehicles) or waited >= min(self.clock.timeouts)

    def _step(self):
        k = self.k
        u = np.empty((len(self.vehicles), 3))
        fs = np.empty(len(self.vehicles), dtype=bool)
        armed = np.empty(len(self.vehicles), dtype=bool)
        for row, link in enumerate(self.vehicles):
            fs[row] = link.failsafe and link.armed
            armed[row] = link.armed
            u[row] = link.command_force()
        out = self.plant.step(u, k)
        out = self.ground.settle(self.plant, out)
        self.recorder.step(k, u, out, fs, armed)
        self.k = k + 1
        return out

    # ----------------------------------------------------------------- outputs

    def summary(self, row: int) -> dict:
        """Counters of vehicle ``row`` (the JSON summary)."""
        link = self.vehicles[row]
        ep = link.ep
        return {
            "status": self.status.value,
            "message": self.status_message,
            "vehicle_id": link.p.vehicle_id,
            "system_id": link.p.system_id,
            "port": self.cfg.bind_of(link.p.vehicle_id)[1],
            "ports": self.cfg.ports,
            "remotes": [f"{h}:{p}" for h, p in self.cfg.remotes_of(link.p.vehicle_id)],
            "mode": link.flight.mode.name,
            "armed": link.armed,
            "command_results": dict(sorted(link.command_results.items())),
            "params_refused": dict(sorted(link.params.refused.items())),
            "param_count": len(link.params),
            "param_events": [[k, name, value] for k, name, value in link.param_events],
            "auto_disarms": link.flight.auto_disarms,
            "mode_changes": link.flight.mode_changes,
            "mission_uploads": link.mission.uploads,
            "clock": self.cfg.clock,
            "steps_done": self.k,
            "steps": self.cfg.steps,
            "rejected": dict(sorted(ep.rejected.items())),
            "rejected_total": int(sum(ep.rejected.values())),
            "ignored": dict(sorted(link.ignored.items())),
            "commands": dict(sorted(link.commands.items())),
            "setpoints_accepted": link.setpoints_accepted,
            "setpoints_replaced": link.setpoints_replaced,
            "failsafe_entries": link.failsafe_entries,
            "failsafe_steps": link.failsafe_steps,
            "late_steps": self.clock.late_steps,
            "deadline_misses": self.clock.deadline_misses,
            "step_lag_s": lag_summary(getattr(self.clock, "lags", ())),
            "peers": {f"{h}:{p}": n for (h, p), n in ep.peers_seen.items()},
            "peers_dropped": ep.peers_dropped,
            "peers_refused": ep.peers_refused,
            "peer_messages": link.ledger.to_list(),
            "peer_messages_untracked": link.ledger.untracked,
            "refused_from": [
                {"address": f"{h}:{p}", "message": name, "reason": why, "count": n}
                for ((h, p), name, why), n in ep.refused_from.items()
            ],
            "untracked": ep.untracked,
            "frames_in": ep.frames_in,
            "frames_out": ep.frames_out,
            "send_errors": ep.send_errors,
            "tlog_records": ep.tlog.records if ep.tlog is not None else 0,
            "signing": self.cfg.signing_key is not None,
        }

    def write_outputs(self) -> None:
        """Write every vehicle's npz and JSON summary (again: the newest state wins)."""
        log_dir = Path(self.cfg.log_dir)
        for row, link in enumerate(self.vehicles):
            self.recorder.write(log_dir, row, link.p.vehicle_id, self.summary(row), link.param_events)
