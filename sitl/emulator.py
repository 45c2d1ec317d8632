"""The plant emulator: one process hosting one or several vehicles stepped together.

One vectorised plant (:class:`fomuav_link.model.plant.FractionalPlant`, or anything with its
``reset``/``step`` contract such as ``fmu.plant.FMUPlant``) carries every vehicle of the process;
each vehicle has its own MAVLink endpoint (:class:`sitl.vehicle.VehicleLink`). A single
``select`` loop serves all sockets (never busy-waits), and the clock decides when to step
(docs/ARCHITECTURE.md, "Lockstep protocol"):

- ``lockstep``: at step ``k`` each vehicle has sent its telemetry stamped ``round(k dt 1000)`` ms
  and re-sends it every ``resend_interval`` s of wall time while waiting. The plant steps
  ``k -> k+1`` once every armed, non-failsafe vehicle holds a setpoint stamped for ``k``. A vehicle
  whose setpoint has not come ``sitl.lockstep_timeout`` s (wall) after the step began enters the
  failsafe (hover thrust ``m_u g e3``) and stops holding the barrier; when no vehicle holds it the
  process steps at the wall-clock rate. Time does not advance before every vehicle of the
  process has been armed once (disarmed vehicles have not taken off; a vehicle disarmed later is
  stepped with zero thrust).
- ``realtime``: step ``k -> k+1`` is due at wall time ``t0 + (k+1) dt`` with each vehicle's newest
  setpoint; a step begun more than ``dt/10`` late counts as late, more than ``dt`` late as a
  deadline miss (the loop then catches up). The failsafe timeout counts simulated time since the
  newest setpoint.

At ``k = steps`` the vehicles stop stepping and keep answering. Outputs (``log_dir``): one
``vehicle_<i>.tlog`` per vehicle (every frame in and out; lockstep timestamps are
:data:`~fomuav_link.transport.tlog.LOCKSTEP_EPOCH_US` + simulated time), and at the end or on
SIGINT/SIGTERM ``vehicle_<i>.npz`` and ``vehicle_<i>_summary.json`` (:mod:`sitl.recorder`).
"""

from __future__ import annotations

import enum
import select
import signal
import socket
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fomuav_link.errors import ConfigError, NumericalError
from fomuav_link.scenario import Scenario
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US, TlogWriter

from .recorder import Recorder
from .telemetry import VehicleSnapshot
from .vehicle import VehicleLink, VehicleParams

__all__ = ["EmulatorConfig", "ExitStatus", "EmulatorResult", "Emulator"]


@dataclass(frozen=True)
class EmulatorConfig:
    """Everything one emulator process needs.

    ``vehicle_ids`` global follower ids hosted here; vehicle ``i`` binds ``host:base_port + i``;
    ``clock`` ``lockstep`` | ``realtime``; ``steps`` control steps to run; ``outs`` extra
    (host, port) destinations that get telemetry unprompted; ``signing_key`` 32 bytes or None;
    ``resend_interval`` s between re-sends of a waiting step's telemetry.
    """

    scenario: Scenario
    vehicle_ids: tuple[int, ...]
    log_dir: Path
    host: str = "127.0.0.1"
    base_port: int = 14540
    clock: str = "lockstep"
    steps: int = 0
    outs: tuple[tuple[str, int], ...] = ()
    signing_key: bytes | None = None
    resend_interval: float = 0.2

    def check(self) -> None:
        """Raise ConfigError naming the offending field."""
        if not self.vehicle_ids:
            raise ConfigError("vehicle_ids: need at least one vehicle id")
        if self.clock not in ("lockstep", "realtime"):
            raise ConfigError(f"clock: must be 'lockstep' or 'realtime', got {self.clock!r}")
        if self.steps < 1:
            raise ConfigError(f"steps: must be >= 1, got {self.steps}")
        dt_ms = self.scenario.clock.dt * 1000.0
        if self.clock == "lockstep" and abs(dt_ms - round(dt_ms)) > 1e-9 * max(1.0, dt_ms):
            raise ConfigError(
                f"clock.dt: lockstep needs a whole number of milliseconds (time_boot_ms), got {self.scenario.clock.dt} s"
            )
        for vid in self.vehicle_ids:
            self.scenario.follower(vid)
            if not 0 < self.base_port + vid < 65536:
                raise ConfigError(f"base_port: {self.base_port} + vehicle id {vid} is not a UDP port")


class ExitStatus(enum.Enum):
    """Why :meth:`Emulator.run` returned."""

    STOPPED = "stopped"  # SIGINT/SIGTERM (or stop()) -- the normal end
    DIVERGED = "diverged"  # the plant reported a non-finite state


@dataclass(frozen=True)
class EmulatorResult:
    """``status``, ``steps_done``, and the realtime clock's ``late_steps``/``deadline_misses``."""

    status: ExitStatus
    steps_done: int
    late_steps: int
    deadline_misses: int
    message: str = ""


class Emulator:
    """Runs the vehicles of ``config`` on ``plant`` (already constructed, not yet reset)."""

    def __init__(self, config: EmulatorConfig, plant):
        config.check()
        self.cfg = config
        self.plant = plant
        sc = config.scenario
        self.dt = sc.clock.dt
        self.lockstep = config.clock == "lockstep"
        self.k = 0
        self.late_steps = 0
        self.deadline_misses = 0
        self._stop = False
        self.links: list[VehicleLink] = []
        for vid in config.vehicle_ids:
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
            )
            ep = MavlinkEndpoint(
                params.system_id,
                1,
                bind=(config.host, config.base_port + vid),
                remotes=config.outs,
                peer_timeout=sc.sitl.peer_timeout,
                signing_key=config.signing_key,
                tlog=TlogWriter(Path(config.log_dir) / f"vehicle_{vid}.tlog"),
                clock_us=self._clock_us,
            )
            self.links.append(VehicleLink(params, ep))
        # lockstep: simulated time stands still while a vehicle waits, so the failsafe needs a
        # wall-clock timeout, longer than setpoint_timeout (a loaded machine stalls processes)
        self.timeouts = np.array(
            [
                sc.sitl.lockstep_timeout if self.lockstep else sc.vehicle_of(vid).setpoint_timeout
                for vid in config.vehicle_ids
            ]
        )
        self.recorder = Recorder(len(self.links), config.steps, self.dt)

    # ----------------------------------------------------------------- clocks

    def _clock_us(self) -> int:
        if self.lockstep:
            return LOCKSTEP_EPOCH_US + int(round(self.k * self.dt * 1e6))
        return time.time_ns() // 1000

    def stop(self) -> None:
        """Ask the loop to end (safe from a signal handler)."""
        self._stop = True

    # ----------------------------------------------------------------- main loop

    def run(self, install_signals: bool = True) -> EmulatorResult:
        """Open the endpoints, serve and step until stopped; always writes the logs."""
        status, message = ExitStatus.STOPPED, ""
        with ExitStack() as stack:
            for link in self.links:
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
                for link in self.links:
                    link.status(2, "plant diverged; stopped")
            finally:
                self.write_outputs()
                close = getattr(self.plant, "close", None)
                if close is not None:
                    close()
        return EmulatorResult(status, self.k, self.late_steps, self.deadline_misses, message)

    def _install_signals(self, stack: ExitStack, wake_w: socket.socket) -> None:
        def handler(signum, frame):
            self.stop()

        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.signal(sig, handler)
            stack.callback(signal.signal, sig, old)
        old_fd = signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False)
        stack.callback(signal.set_wakeup_fd, old_fd)

    def _snapshot(self, row: int, out, k: int, u_applied) -> VehicleSnapshot:
        link = self.links[row]
        return VehicleSnapshot(
            k=k,
            time_boot_ms=link.time_boot_ms(k),
            x=out.x[row],
            v=out.v[row],
            m_true=float(out.m_true[row]),
            u_applied=u_applied[row],
            armed=link.armed,
            failsafe=link.failsafe,
        )

    def _enter_step(self, out, now: float) -> None:
        for row, link in enumerate(self.links):
            link.begin_step(self._snapshot(row, out, self.k, out.u_applied))
        self._step_began = now
        self._last_send = now

    def _loop(self, wake_r: socket.socket) -> None:
        out = self.plant.reset()
        self.recorder.initial(out)
        now = time.monotonic()
        self._enter_step(out, now)
        fds = {link.ep.fileno(): link for link in self.links}
        readers = [wake_r, *[link.ep._require() for link in self.links]]
        started = False
        last_step_wall = now
        t0 = now
        next_housekeeping = now
        steps = self.cfg.steps
        resend = self.cfg.resend_interval
        while not self._stop:
            # ---- how long may we sleep?
            deadline = self._last_send + resend
            if next_housekeeping < deadline:
                deadline = next_housekeeping
            if started and self.k < steps:
                if self.lockstep:
                    holders = [i for i, ln in enumerate(self.links) if ln.holds_barrier and ln.pending is None]
                    if holders:
                        deadline = min(deadline, self._step_began + float(self.timeouts[holders].min()))
                    if not any(ln.holds_barrier for ln in self.links):
                        deadline = min(deadline, last_step_wall + self.dt)
                else:
                    deadline = min(deadline, t0 + (self.k + 1) * self.dt)
            timeout = max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select(readers, [], [], timeout)
            now = time.monotonic()
            for sock in ready:
                if sock is wake_r:
                    try:
                        wake_r.recv(4096)
                    except BlockingIOError:
                        pass
                    continue
                link = fds[sock.fileno()]
                link.handle(link.ep.receive(now=now), self.k, finished=self.k >= steps)
            if self._stop:
                break
            if now >= next_housekeeping:
                for link in self.links:
                    link.housekeeping(now)
                next_housekeeping = now + 0.25
            if not started:
                if all(ln.armed for ln in self.links):
                    started = True
                    self._step_began = last_step_wall = t0 = now
                    for ln in self.links:
                        ln.latest_k = self.k
            stepped = False
            if started and self.k < steps:
                if self.lockstep:
                    for i, ln in enumerate(self.links):
                        if ln.holds_barrier and ln.pending is None and now - self._step_began >= self.timeouts[i]:
                            ln.enter_failsafe(f"no setpoint for {self.timeouts[i]:g} s")
                    holders = [ln for ln in self.links if ln.holds_barrier]
                    if holders:
                        go = all(ln.pending is not None for ln in holders)
                    else:
                        go = now - last_step_wall >= self.dt
                else:
                    due = t0 + (self.k + 1) * self.dt
                    go = now >= due
                    if go:
                        lag = now - due
                        if lag > 0.1 * self.dt:
                            self.late_steps += 1
                        if lag > self.dt:
                            self.deadline_misses += 1
                        for i, ln in enumerate(self.links):
                            if ln.holds_barrier and (self.k - ln.latest_k) * self.dt >= self.timeouts[i]:
                                ln.enter_failsafe(f"no setpoint for {self.timeouts[i]:g} s")
                if go:
                    out = self._step()
                    last_step_wall = now
                    self._enter_step(out, now)
                    stepped = True
                    if self.k == steps:
                        self.write_outputs()
            if not stepped and now - self._last_send >= resend:
                for link in self.links:
                    link.send_telemetry(full=True)
                self._last_send = now

    def _step(self):
        k = self.k
        u = np.empty((len(self.links), 3))
        fs = np.empty(len(self.links), dtype=bool)
        armed = np.empty(len(self.links), dtype=bool)
        for row, link in enumerate(self.links):
            fs[row] = link.failsafe and link.armed
            armed[row] = link.armed
            u[row] = link.command_force()
        out = self.plant.step(u, k)
        self.recorder.step(k, u, out, fs, armed)
        self.k = k + 1
        return out

    # ----------------------------------------------------------------- outputs

    def summary(self, row: int) -> dict:
        """Counters of vehicle ``row`` (the JSON summary)."""
        link = self.links[row]
        ep = link.ep
        return {
            "vehicle_id": link.p.vehicle_id,
            "system_id": link.p.system_id,
            "port": self.cfg.base_port + link.p.vehicle_id,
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
            "late_steps": self.late_steps,
            "deadline_misses": self.deadline_misses,
            "peers": {f"{h}:{p}": n for (h, p), n in ep.peers_seen.items()},
            "peers_dropped": ep.peers_dropped,
            "frames_in": ep.frames_in,
            "frames_out": ep.frames_out,
            "send_errors": ep.send_errors,
            "tlog_records": ep.tlog.records if ep.tlog is not None else 0,
            "signing": self.cfg.signing_key is not None,
        }

    def write_outputs(self) -> None:
        """Write every vehicle's npz and JSON summary (again: the newest state wins)."""
        log_dir = Path(self.cfg.log_dir)
        for row, link in enumerate(self.links):
            self.recorder.write(log_dir, row, link.p.vehicle_id, self.summary(row))
