"""The follower controller process: one follower's controller between its vehicle (MAVLink) and
its neighbours (zenoh) -- or K followers in one process (``[run] followers_per_process``,
docs/scale.md), each step the same per follower, one vectorised controller of ``n = K``.

Per control step ``k`` (``t_k = k dt``), lockstep clock::

    x, v      wait for the vehicle's LOCAL_POSITION_NED of step k (float32 on the wire, NEU here)
    publish   (k, t_k, x, v) on fomuav/<run>/uav/<i>/state, batched floor(tau/dt) steps a message
    wait      until every neighbour j's newest step covers t_k - tau_ij (no global barrier)
    samples   neighbour j at query_time(k, dt, tau_ij) from its DelayedHistory (the one
              interpolation; before t = 0 its step-0 sample), in Topology.neighbours order
    e, ev     network.containment_errors with the controller's leader sign
    u_c       make_controller(scenario, n=1).step(k, e, ev, x, v)
    send      the setpoint of step k (scenario.controller.setpoint kind) + the step's signals
              (every SIGNALS_EVERY-th step, staggered by UAV: timebase.staggered; in the same
              datagram)

At ``k = steps`` it reads the last telemetry, publishes it and computes ``e, ev`` (no control),
as the in-process simulator records them. This is, operation for operation, what
:func:`fomuav_link.sim.simulate` does with ``wire="mavlink"``, so the trajectories agree to the
last bit when the arithmetic is the same.

Real-time clock: the vehicle steps on the wall clock; the follower takes the newest telemetry
(skipped steps are deadline misses), waits for neighbours at most ``rt_wait`` of a step, and
otherwise evaluates a late neighbour at its newest sample (counted as ``late``).

Outputs ``<out>/controller_<i>.npz``: ``k`` (K+1,), ``x``, ``v`` (K+1, 3) as read, ``e``, ``ev``
(K+1, 3), ``s``, ``nn``, ``u_c`` (K, 3), ``m_hat`` (K,), ``step_wall`` (K+1,) wall time at which each
step's telemetry was read (s since the Unix epoch), counters in ``stats_json``; written on every exit path.
"""

from __future__ import annotations

import gc
import json
import resource
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fomuav_link.control import make_controller
from fomuav_link.errors import ConfigError, NumericalError, ProcessLost, StepTimeout
from fomuav_link.network import DelayedHistory, Topology, containment_errors, query_time
from fomuav_link.scenario import Scenario
from fomuav_link.timebase import delay_steps, staggered
from fomuav_link.transport.bus import STATE_DTYPE, BatchingPublisher, StateInbox, batch_size_for
from fomuav_link.transport.safe_io import atomic_write

from .process import StopRequested, outgoing_delays, receivers_of
from .vehicle_client import SIGNALS_EVERY, VehicleAccess

__all__ = ["FollowerStats", "Follower", "NeighbourFeed", "needed_step"]

_T_IMPORT = time.time()


def _context_switches() -> int:
    """Voluntary + involuntary context switches of this process so far (all threads; getrusage)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_nvcsw + ru.ru_nivcsw


def needed_step(k: int, dt: float, delay_s: float) -> int:
    """The newest neighbour step a receiver at step ``k`` needs for delay ``delay_s``:
    ``k - delay_steps(delay_s, dt).lag`` (the sample itself, or the later sample of the
    interpolation); never below 0."""
    return max(0, k - delay_steps(delay_s, dt).lag)


class NeighbourFeed:
    """One neighbour's records, evaluated at ``t_k - tau`` for a receiver at step ``k``.

    When ``tau/dt`` is a whole number ``m`` (as :func:`~fomuav_link.network.query_time` decides)
    the value is the record of step ``max(0, k - m)`` itself: exactly what
    :class:`~fomuav_link.network.DelayedHistory` returns there (``interpolate`` gives ``x_a`` when
    the query time equals ``t_a``, and the first sample before it), without its per-step
    bookkeeping. Otherwise records go into a DelayedHistory and it interpolates. A neighbour that
    has not reached the step (lost and held, or late in real time) is evaluated at its newest
    record (``late``).
    """

    def __init__(self, dt: float, delay_s: float):
        self.dt, self.delay_s = float(dt), float(delay_s)
        d = delay_steps(delay_s, dt)
        self.exact, self.m = d.exact, d.lag
        self._buf = np.empty(0, dtype=STATE_DTYPE)
        self._hist = None if self.exact else DelayedHistory(dt, delay_s + 4 * dt)

    def sample(self, k: int, fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(x (1, 3), v (1, 3), late)`` for a receiver at step ``k``; ``fresh`` the records
        received since the last call (``STATE_DTYPE``)."""
        buf = self._buf
        if fresh.size:
            buf = fresh if buf.size == 0 else np.concatenate((buf, fresh))
        if self.exact:
            need = k - self.m
            ks = buf["k"]
            if need <= ks[0]:
                i = 0  # before the first record: the first record (t < 0: the step-0 sample)
            else:
                i = need - int(ks[0])
                if i >= ks.shape[0] or ks[i] != need:  # gaps (real time) or not there yet
                    i = int(np.searchsorted(ks, need, side="right")) - 1
            late = int(ks[i]) < need and int(ks[-1]) < need
            self._buf = buf[i:]
            r = buf[i]
            return r["x"][None, :], r["v"][None, :], late
        h = self._hist
        need = needed_step(k, self.dt, self.delay_s)
        take = int(np.searchsorted(buf["k"], need, side="right"))
        if take == 0 and h.newest_step is None and buf.size:
            take = 1  # real time: a late starter's first sample is newer than needed
        for r in buf[:take]:
            h.add(int(r["k"]), r["x"], r["v"])
        self._buf = buf[take:]
        tq = query_time(k, self.dt, self.delay_s)
        late = not h.ready(tq)
        if late:
            tq = h.newest_step * self.dt
        xj, vj = h.at(tq)
        return xj[None, :], vj[None, :], late


@dataclass
class FollowerStats:
    """Counters of one follower run (written into the npz and printed at the end)."""

    uav: int
    steps_done: int = -1
    status: str = "starting"
    message: str = ""
    batch_size: int = 1
    wait_neighbours_s: float = 0.0
    wait_vehicle_s: float = 0.0
    compute_s: float = 0.0
    late_neighbour_samples: int = 0
    deadline_misses: int = 0
    callback_errors: int = 0
    inbox_gaps: int = 0
    lost_neighbours: list = field(default_factory=list)
    latency: dict = field(default_factory=dict)
    link: dict = field(default_factory=dict)
    wall_s: float = 0.0
    cpu_start_s: float = 0.0  # process CPU (all threads) when armed: imports, sessions, handshakes
    cpu_s: float = 0.0  # process CPU at the end
    process_members: int = 1  # followers hosted by the process (CPU figures are its CPU / this)
    ctx_switches_start: float = 0.0  # the process's context switches (all threads) when armed, / members
    ctx_switches: float = 0.0  # the same at the end


@dataclass
class _Member:
    """One hosted follower's own parts: its vehicle link, neighbour links, feeds, inbox, publisher,
    records and stats."""

    uav: int
    link: VehicleAccess
    links: tuple
    inbox: StateInbox
    rec: dict
    stats: FollowerStats
    feeds: list = field(default_factory=list)
    weights: list = field(default_factory=list)
    lags: list = field(default_factory=list)
    pub: BatchingPublisher | None = None


class Follower:
    """Follower controllers hosted by one process (no I/O in the constructor; :meth:`run` does the
    work): one follower by default, or several (``[run] followers_per_process``), vectorised as the
    simulator is (one controller of ``n = K``; shape-independent arithmetic, so each follower's
    numbers are those it computes alone). Several followers a process need the lockstep clock.

    Args:
        scenario: the resolved scenario.
        uav: this follower's global id, or a tuple of ids.
        bus: an open state bus (zenoh session) of this process (for a tuple: listening for all).
        link: the (unopened) link to its vehicle (:class:`VehicleAccess`; over MAVLink a
            :class:`VehicleClient`), or a list, one per id.
        out_dir: where ``controller_<uav>.npz`` goes (one file per follower).
        hold_lost: ``continue`` policy: a lost neighbour's last sample stands for later steps.
        start_timeout: s to reach the vehicle and see every receiver alive.
        step_timeout: s of wall time a lockstep wait may take before it is an error.
        signals_every: send the controller signals to the vehicle every this many steps (0: never;
            default :data:`SIGNALS_EVERY`).
    """

    def __init__(
        self,
        scenario: Scenario,
        uav: int | tuple[int, ...],
        bus,
        link: VehicleAccess | list[VehicleAccess],
        out_dir: Path,
        *,
        hold_lost: bool = False,
        start_timeout: float = 30.0,
        step_timeout: float = 30.0,
        signals_every: int = SIGNALS_EVERY,
        rt_wait: float = 0.5,
    ):
        self.sc = scenario
        self.uavs = (int(uav),) if isinstance(uav, (int, np.integer)) else tuple(int(u) for u in uav)
        self.vehicle_links = list(link) if isinstance(link, (list, tuple)) else [link]
        if len(self.vehicle_links) != len(self.uavs) or not self.uavs:
            raise ConfigError(f"link: need one vehicle link per follower id {list(self.uavs)}")
        self.uav = self.uavs[0]
        self.link = self.vehicle_links[0]
        self.bus = bus
        self.out_dir = Path(out_dir)
        self.hold_lost = hold_lost
        self.start_timeout = start_timeout
        self.step_timeout = step_timeout
        self.signals_every = int(signals_every)
        self.realtime = scenario.clock.mode == "realtime"
        if self.realtime and len(self.uavs) > 1:
            raise ConfigError("run.followers_per_process: several followers a process need the lockstep clock")
        self.rt_wait = rt_wait
        self.all_stats = [FollowerStats(uav=u, process_members=len(self.uavs)) for u in self.uavs]
        self.stats = self.all_stats[0]

    def _record_arrays(self, steps: int) -> dict[str, np.ndarray]:
        K1 = steps + 1
        return {
            "k": np.arange(K1),
            "x": np.full((K1, 3), np.nan),
            "v": np.full((K1, 3), np.nan),
            "e": np.full((K1, 3), np.nan),
            "ev": np.full((K1, 3), np.nan),
            "s": np.full((steps, 3), np.nan),
            "nn": np.full((steps, 3), np.nan),
            "u_c": np.full((steps, 3), np.nan),
            "m_hat": np.full(steps, np.nan),
            "step_wall": np.full(K1, np.nan),
        }

    def run(self) -> FollowerStats:
        """Connect, arm, run every step, write the logs. Returns the (first) follower's stats
        (``status`` says how it ended; :attr:`all_stats` has one per hosted follower)."""
        sc = self.sc
        dt, steps = sc.clock.dt, sc.clock.steps
        topo = Topology.from_scenario(sc)
        hosted = set(self.uavs)
        members = []
        for u, vlink, st in zip(self.uavs, self.vehicle_links, self.all_stats, strict=True):
            links = topo.neighbours(u)
            inbox = StateInbox([ln.sender for ln in links], hold_lost=self.hold_lost)
            members.append(_Member(u, vlink, links, inbox, self._record_arrays(steps), st))
        receivers = {r for u in self.uavs for r in receivers_of(topo, u)} - hosted
        wall0 = time.monotonic()
        label = "follower " + ",".join(str(u) for u in self.uavs)
        try:
            alive: set[int] = set()

            def on_alive(u: int, up: bool) -> None:
                if up:
                    alive.add(u)
                else:
                    alive.discard(u)
                    for m in members:
                        m.inbox.lose(u)

            for m in members:
                m.feeds = [NeighbourFeed(dt, ln.delay_s) for ln in m.links]
                for ln in m.links:
                    self.bus.subscribe(ln.sender, m.inbox, measure_latency=self.realtime)
            self.bus.watch_alive(on_alive)
            ctrl = make_controller(sc, len(members))
            for m in members:
                m.pub = BatchingPublisher(
                    m.uav, self.bus.publisher(m.uav), batch_size_for(outgoing_delays(topo, m.uav), dt)
                )
                m.stats.batch_size = m.pub.size
                m.weights = [np.float64(ln.weight) for ln in m.links]
                m.lags = [(ln.sender, delay_steps(ln.delay_s, dt).lag) for ln in m.links]  # needed_step, per step
            for m in members:
                m.link.open()
                m.link.connect(self.start_timeout)
                self._log(f"vehicle {m.uav} answered")
            for m in members:
                self.bus.declare_alive(m.uav)
            deadline = time.monotonic() + self.start_timeout
            while not receivers <= alive:
                if time.monotonic() > deadline:
                    raise ProcessLost(
                        f"{label}: receivers {sorted(receivers - alive)} not alive after {self.start_timeout:.0f} s"
                    )
                time.sleep(0.01)
            self._log(f"receivers {sorted(receivers)} alive")
            for m in members:
                m.link.arm(self.start_timeout)
            self._log("armed, running")
            gc.freeze()  # start-up objects out of the collector's sight: no long collections mid-run
            cpu0, cs0 = time.process_time(), _context_switches()
            for m in members:
                m.stats.cpu_start_s = cpu0 / len(members)
                m.stats.ctx_switches_start = cs0 / len(members)
                m.stats.status = "running"
            leader_sign = ctrl.leader_sign
            K = len(members)
            X, V, E, EV = (np.empty((K, 3)) for _ in range(4))
            k = k_ctrl = 0
            while k <= steps:
                for i, m in enumerate(members):
                    t0 = time.monotonic()
                    k_read, x, v = m.link.wait_state(k, self.step_timeout, newest=self.realtime)
                    m.stats.wait_vehicle_s += time.monotonic() - t0
                    if k_read != k:  # real time (one follower a process): the vehicle moved on while we worked
                        m.stats.deadline_misses += k_read - k
                        k = k_read
                    X[i], V[i] = x, v
                if k > steps:
                    break
                t1 = time.monotonic()
                for i, m in enumerate(members):
                    m.rec["step_wall"][k] = time.time()
                    m.rec["x"][k], m.rec["v"][k] = X[i], V[i]
                    m.pub.add(k, k * dt, X[i], V[i])
                    if k == steps:
                        m.pub.flush(final=True)
                for i, m in enumerate(members):
                    t_w = time.monotonic()
                    needs = {s: (k - lag if k > lag else 0) for s, lag in m.lags}
                    self._wait_neighbours(m.inbox, needs, t1, dt)
                    t2 = time.monotonic()
                    m.stats.wait_neighbours_s += t2 - t_w
                    samples = []
                    for ln, w, feed in zip(m.links, m.weights, m.feeds):
                        xj, vj, late = feed.sample(k, m.inbox.drain(ln.sender))
                        m.stats.late_neighbour_samples += late
                        samples.append((w, ln.is_leader, xj, vj))
                    e, ev = containment_errors(X[i][None, :], V[i][None, :], samples, leader_sign=leader_sign)
                    E[i], EV[i] = e[0], ev[0]
                    m.rec["e"][k], m.rec["ev"][k] = e[0], ev[0]
                    m.stats.compute_s += time.monotonic() - t2
                if k == steps:
                    for m in members:
                        m.stats.steps_done = k
                    break
                t3 = time.monotonic()
                while k_ctrl < k:  # real time, steps skipped: the controller's memory needs every step
                    skipped = ctrl.step(k_ctrl, E, EV, X, V)  # held errors, not sent
                    for i, m in enumerate(members):
                        m.rec["e"][k_ctrl], m.rec["ev"][k_ctrl] = E[i], EV[i]
                        m.rec["s"][k_ctrl], m.rec["nn"][k_ctrl] = skipped.s[i], skipped.nn[i]
                        m.rec["u_c"][k_ctrl], m.rec["m_hat"][k_ctrl] = skipped.u_c[i], skipped.m_hat[i]
                    k_ctrl += 1
                out = ctrl.step(k, E, EV, X, V)
                k_ctrl = k + 1
                for i, m in enumerate(members):
                    u = out.u_c[i]
                    if not np.all(np.isfinite(u)):
                        raise NumericalError(f"follower {m.uav}: commanded force became non-finite at step {k}")
                    if staggered(k, m.uav, self.signals_every):
                        m.link.send_step(
                            k,
                            u,
                            {"s": out.s[i], "e": E[i], "ev": EV[i], "nn": out.nn[i], "u_c": u},
                            {"m_hat": float(out.m_hat[i])},
                        )
                    else:
                        m.link.send_step(k, u)
                    m.rec["s"][k], m.rec["nn"][k], m.rec["u_c"][k] = out.s[i], out.nn[i], u
                    m.rec["m_hat"][k] = out.m_hat[i]
                    m.stats.steps_done = k
                share = (time.monotonic() - t3) / K
                for m in members:
                    m.stats.compute_s += share
                k += 1
            for m in members:
                m.stats.status, m.stats.message = "completed", ""
                self.bus.declare_done(m.uav)
        except StopRequested as exc:
            for m in members:
                m.stats.status, m.stats.message = "interrupted", f"stopped by {exc}"
        except Exception as exc:
            for m in members:
                m.stats.status, m.stats.message = "failed", f"{type(exc).__name__}: {exc}"
            raise
        finally:
            wall, cpu, cs = time.monotonic() - wall0, time.process_time(), _context_switches()
            latency = getattr(self.bus, "latency", None)
            for m in members:
                st = m.stats
                st.wall_s = wall
                st.cpu_s = cpu / len(members)  # the process's CPU, shared out over its followers
                st.ctx_switches = cs / len(members)
                st.callback_errors = self.bus.callback_errors.count
                if self.bus.callback_errors.first:
                    st.message += f" (first callback error: {self.bus.callback_errors.first})"
                st.inbox_gaps = m.inbox.gaps
                st.lost_neighbours = sorted(m.inbox.lost)
                st.latency = latency.summary() if latency is not None else {}
                st.link = asdict(m.link.stats)
                self._write(m.uav, m.rec, st)
            for m in members:
                m.link.close()
        return self.stats

    def _log(self, text: str) -> None:
        who = ",".join(str(u) for u in self.uavs)
        print(f"[{time.time() - _T_IMPORT:7.3f} s] follower {who}: {text}", file=sys.stderr, flush=True)

    def _wait_neighbours(self, inbox: StateInbox, needs: dict[int, int], t_read: float, dt: float) -> None:
        if not self.realtime:
            inbox.wait_for(needs, timeout=self.step_timeout)
            return
        # every neighbour's first sample is needed whatever the clock (nothing to hold before it)
        inbox.wait_for({j: 0 for j in needs}, timeout=self.step_timeout)
        try:
            inbox.wait_for(needs, timeout=max(0.0, t_read + self.rt_wait * dt - time.monotonic()))
        except StepTimeout:
            pass  # evaluated at the newest samples, counted as late

    def _write(self, uav: int, rec: dict[str, np.ndarray], stats: FollowerStats) -> Path:
        stats_json = np.array(json.dumps(asdict(stats)))
        return atomic_write(
            self.out_dir / f"controller_{uav}.npz", lambda fh: np.savez(fh, **rec, stats_json=stats_json)
        )
