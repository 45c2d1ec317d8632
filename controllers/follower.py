"""The follower controller process: one follower's controller between its vehicle (MAVLink) and
its neighbours (zenoh).

Per control step ``k`` (``t_k = k dt``), lockstep clock::

    x, v      wait for the vehicle's LOCAL_POSITION_NED of step k (float32 on the wire, NEU here)
    publish   (k, t_k, x, v) on fomuav/<run>/uav/<i>/state, batched floor(tau/dt) steps a message
    wait      until every neighbour j's newest step covers t_k - tau_ij (no global barrier)
    samples   neighbour j at query_time(k, dt, tau_ij) from its DelayedHistory (the one
              interpolation; before t = 0 its step-0 sample), in Topology.neighbours order
    e, ev     network.containment_errors with the controller's leader sign
    u_c       make_controller(scenario, n=1).step(k, e, ev, x, v)
    send      the setpoint of step k (scenario.controller.setpoint kind) + the step's signals
              (every SIGNALS_EVERY-th step, in the same datagram)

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

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fomuav_link.control import make_controller
from fomuav_link.errors import NumericalError, ProcessLost, StepTimeout
from fomuav_link.network import DelayedHistory, Topology, containment_errors, query_time
from fomuav_link.scenario import Scenario
from fomuav_link.timebase import delay_steps
from fomuav_link.transport.bus import STATE_DTYPE, BatchingPublisher, StateInbox, batch_size_for

from .process import StopRequested, outgoing_delays, receivers_of
from .vehicle_client import SIGNALS_EVERY, VehicleAccess

__all__ = ["FollowerStats", "Follower", "NeighbourFeed", "needed_step"]

_T_IMPORT = time.time()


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


class Follower:
    """One follower controller (no I/O in the constructor; :meth:`run` does the work).

    Args:
        scenario: the resolved scenario.
        uav: this follower's global id.
        bus: an open state bus (zenoh session) of this process.
        link: the (unopened) link to its vehicle (:class:`VehicleAccess`; over MAVLink a
            :class:`VehicleClient`).
        out_dir: where ``controller_<uav>.npz`` goes.
        hold_lost: ``continue`` policy: a lost neighbour's last sample stands for later steps.
        start_timeout: s to reach the vehicle and see every receiver alive.
        step_timeout: s of wall time a lockstep wait may take before it is an error.
        signals_every: send the controller signals to the vehicle every this many steps (0: never;
            default :data:`SIGNALS_EVERY`).
    """

    def __init__(
        self,
        scenario: Scenario,
        uav: int,
        bus,
        link: VehicleAccess,
        out_dir: Path,
        *,
        hold_lost: bool = False,
        start_timeout: float = 30.0,
        step_timeout: float = 30.0,
        signals_every: int = SIGNALS_EVERY,
        rt_wait: float = 0.5,
    ):
        self.sc = scenario
        self.uav = int(uav)
        self.bus = bus
        self.link = link
        self.out_dir = Path(out_dir)
        self.hold_lost = hold_lost
        self.start_timeout = start_timeout
        self.step_timeout = step_timeout
        self.signals_every = int(signals_every)
        self.realtime = scenario.clock.mode == "realtime"
        self.rt_wait = rt_wait
        self.stats = FollowerStats(uav=self.uav)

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
        """Connect, arm, run every step, write the log. Returns the stats (``status`` says how it ended)."""
        sc, uav, st = self.sc, self.uav, self.stats
        dt, steps = sc.clock.dt, sc.clock.steps
        topo = Topology.from_scenario(sc)
        links = topo.neighbours(uav)
        senders = [ln.sender for ln in links]
        receivers = set(receivers_of(topo, uav))
        rec = self._record_arrays(steps)
        wall0 = time.monotonic()
        inbox = StateInbox(senders, hold_lost=self.hold_lost)
        try:
            feeds = [NeighbourFeed(dt, ln.delay_s) for ln in links]
            alive: set[int] = set()

            def on_alive(u: int, up: bool) -> None:
                if up:
                    alive.add(u)
                else:
                    alive.discard(u)
                    inbox.lose(u)

            for s in senders:
                self.bus.subscribe(s, inbox, measure_latency=self.realtime)
            self.bus.watch_alive(on_alive)
            ctrl = make_controller(sc, 1)
            pub = BatchingPublisher(uav, self.bus.publisher(uav), batch_size_for(outgoing_delays(topo, uav), dt))
            st.batch_size = pub.size
            self.link.open()
            self.link.connect(self.start_timeout)
            self._log(f"vehicle {uav} answered")
            self.bus.declare_alive(uav)
            deadline = time.monotonic() + self.start_timeout
            while not receivers <= alive:
                if time.monotonic() > deadline:
                    raise ProcessLost(
                        f"follower {uav}: receivers {sorted(receivers - alive)} not alive "
                        f"after {self.start_timeout:.0f} s"
                    )
                time.sleep(0.01)
            self._log(f"receivers {sorted(receivers)} alive")
            self.link.arm(self.start_timeout)
            self._log("armed, running")
            st.cpu_start_s = time.process_time()
            st.status = "running"
            leader_sign = ctrl.leader_sign
            weights = [np.float64(ln.weight) for ln in links]
            lags = [(ln.sender, delay_steps(ln.delay_s, dt).lag) for ln in links]  # needed_step, per step
            k = k_ctrl = 0
            while k <= steps:
                t0 = time.monotonic()
                k_read, x, v = self.link.wait_state(k, self.step_timeout, newest=self.realtime)
                t1 = time.monotonic()
                st.wait_vehicle_s += t1 - t0
                if k_read != k:  # real time: the vehicle moved on while we worked
                    st.deadline_misses += k_read - k
                    k = k_read
                    if k > steps:
                        break
                rec["step_wall"][k] = time.time()
                rec["x"][k], rec["v"][k] = x, v
                pub.add(k, k * dt, x, v)
                if k == steps:
                    pub.flush(final=True)
                needs = {s: (k - lag if k > lag else 0) for s, lag in lags}
                self._wait_neighbours(inbox, needs, t1, dt)
                t2 = time.monotonic()
                st.wait_neighbours_s += t2 - t1
                samples = []
                for ln, w, feed in zip(links, weights, feeds):
                    xj, vj, late = feed.sample(k, inbox.drain(ln.sender))
                    st.late_neighbour_samples += late
                    samples.append((w, ln.is_leader, xj, vj))
                e, ev = containment_errors(x[None, :], v[None, :], samples, leader_sign=leader_sign)
                rec["e"][k], rec["ev"][k] = e[0], ev[0]
                if k == steps:
                    st.steps_done = k
                    break
                while k_ctrl < k:  # real time, steps skipped: the controller's memory needs every step
                    skipped = ctrl.step(k_ctrl, e, ev, x[None, :], v[None, :])  # held errors, not sent
                    rec["e"][k_ctrl], rec["ev"][k_ctrl] = e[0], ev[0]
                    rec["s"][k_ctrl], rec["nn"][k_ctrl] = skipped.s[0], skipped.nn[0]
                    rec["u_c"][k_ctrl], rec["m_hat"][k_ctrl] = skipped.u_c[0], skipped.m_hat[0]
                    k_ctrl += 1
                out = ctrl.step(k, e, ev, x[None, :], v[None, :])
                k_ctrl = k + 1
                u = out.u_c[0]
                if not np.all(np.isfinite(u)):
                    raise NumericalError(f"follower {uav}: commanded force became non-finite at step {k}")
                if self.signals_every and k % self.signals_every == 0:
                    self.link.send_step(
                        k,
                        u,
                        {"s": out.s[0], "e": e[0], "ev": ev[0], "nn": out.nn[0], "u_c": u},
                        {"m_hat": float(out.m_hat[0])},
                    )
                else:
                    self.link.send_step(k, u)
                rec["s"][k], rec["nn"][k], rec["u_c"][k], rec["m_hat"][k] = out.s[0], out.nn[0], u, out.m_hat[0]
                st.compute_s += time.monotonic() - t2
                st.steps_done = k
                k += 1
            st.status, st.message = "completed", ""
            self.bus.declare_done(uav)
        except StopRequested as exc:
            st.status, st.message = "interrupted", f"stopped by {exc}"
        except Exception as exc:
            st.status, st.message = "failed", f"{type(exc).__name__}: {exc}"
            raise
        finally:
            st.wall_s = time.monotonic() - wall0
            st.cpu_s = time.process_time()
            st.callback_errors = self.bus.callback_errors.count
            if self.bus.callback_errors.first:
                st.message += f" (first callback error: {self.bus.callback_errors.first})"
            st.inbox_gaps = inbox.gaps
            st.lost_neighbours = sorted(inbox.lost)
            latency = getattr(self.bus, "latency", None)
            st.latency = latency.summary() if latency is not None else {}
            st.link = asdict(self.link.stats)
            self._write(rec)
            self.link.close()
        return st

    def _log(self, text: str) -> None:
        print(f"[{time.time() - _T_IMPORT:7.3f} s] follower {self.uav}: {text}", file=sys.stderr, flush=True)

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

    def _write(self, rec: dict[str, np.ndarray]) -> Path:
        path = self.out_dir / f"controller_{self.uav}.npz"
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **rec, stats_json=np.array(json.dumps(asdict(self.stats))))
        tmp.replace(path)
        return path
