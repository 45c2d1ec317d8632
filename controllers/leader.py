"""The leader process: publishes one leader's reference on the state bus, depending on no one.

Per step ``k`` it computes :class:`fomuav_link.control.Leader` ``.step(k)`` (position and a-order
velocity, float64, built exactly as the in-process simulator builds it,
:func:`fomuav_link.control.leaders_from_scenario`) and publishes ``(k, t_k, x, v_alpha)`` on
``fomuav/<run>/uav/<id>/state``. Lockstep: it runs ahead freely, in batches of ``batch`` steps
(followers read it at exact stamps, so how far ahead it is changes nothing). Real time: step ``k``
is published at wall time ``t0 + k dt`` (batched ``floor(tau/dt)`` steps, like a follower).

Writes ``<out>/leader_<id>.npz``: ``k`` (K+1,), ``x``, ``v_alpha`` (K+1, 3). With ``vehicle``
(a :class:`fomuav_link.sitl.kinematic.KinematicVehicle`) the leader is also a MAVLink vehicle:
each step's state goes out as its telemetry and into its ``vehicle_<id>.tlog``.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fomuav_link.errors import ProcessLost
from fomuav_link.network import Topology
from fomuav_link.scenario import Scenario
from fomuav_link.transport.bus import BatchingPublisher, batch_size_for
from fomuav_link.transport.safe_io import atomic_write

from .process import StopRequested, outgoing_delays, receivers_of

__all__ = ["LeaderProcess", "LeaderStats", "LOCKSTEP_BATCH"]

LOCKSTEP_BATCH = 64  # records a message when running ahead


@dataclass
class LeaderStats:
    """How a leader run ended: ``status``, last step published, messages sent, wall s."""

    uav: int
    status: str = "starting"
    steps_done: int = -1
    messages: int = 0
    wall_s: float = 0.0
    message: str = ""


class LeaderProcess:
    """One leader (no I/O in the constructor; :meth:`run` does the work).

    Args:
        scenario: the resolved scenario.
        uav: the leader's global id.
        bus: an open state bus of this process.
        out_dir: where ``leader_<uav>.npz`` goes.
        start_timeout: s to wait for every follower that listens to it to be alive.
    """

    def __init__(self, scenario: Scenario, uav: int, bus, out_dir: Path, *, start_timeout: float = 30.0, vehicle=None):
        self.vehicle = vehicle
        self.sc = scenario
        self.uav = int(uav)
        self.bus = bus
        self.out_dir = Path(out_dir)
        self.start_timeout = start_timeout
        self.stats = LeaderStats(uav=self.uav)

    def run(self) -> LeaderStats:
        from fomuav_link.control import leaders_from_scenario

        sc, st = self.sc, self.stats
        dt, steps = sc.clock.dt, sc.clock.steps
        index = sc.leader_ids.index(self.uav)
        leader = leaders_from_scenario(sc)[index]
        topo = Topology.from_scenario(sc)
        receivers = set(receivers_of(topo, self.uav))
        realtime = sc.clock.mode == "realtime"
        size = batch_size_for(outgoing_delays(topo, self.uav), dt) if realtime else LOCKSTEP_BATCH
        xs = np.full((steps + 1, 3), np.nan)
        vs = np.full((steps + 1, 3), np.nan)
        alive: set[int] = set()
        wall0 = time.monotonic()
        try:
            self.bus.watch_alive(lambda u, up: alive.add(u) if up else alive.discard(u))
            pub = BatchingPublisher(self.uav, self.bus.publisher(self.uav), size)
            self.bus.declare_alive(self.uav)
            deadline = time.monotonic() + self.start_timeout
            while not receivers <= alive:
                if time.monotonic() > deadline:
                    raise ProcessLost(
                        f"leader {self.uav}: receivers {sorted(receivers - alive)} not alive "
                        f"after {self.start_timeout:.0f} s"
                    )
                time.sleep(0.01)
            st.status = "running"
            gc.freeze()  # start-up objects out of the collector's sight: no long collections mid-run
            t0 = time.monotonic()
            for k in range(steps + 1):
                if realtime:
                    delay = t0 + k * dt - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                s = leader.step(k)
                xs[k], vs[k] = s.x, s.v_alpha
                pub.add(k, k * dt, s.x, s.v_alpha)
                if self.vehicle is not None:
                    self.vehicle.step(k, s.x, s.v_alpha)
                st.steps_done = k
            pub.flush(final=True)
            st.messages = pub.messages
            st.status = "completed"
            self.bus.declare_done(self.uav)
        except StopRequested as exc:
            st.status, st.message = "interrupted", f"stopped by {exc}"
        finally:
            st.wall_s = time.monotonic() - wall0
            arrays = {"k": np.arange(steps + 1), "x": xs, "v_alpha": vs}
            atomic_write(self.out_dir / f"leader_{self.uav}.npz", lambda fh: np.savez(fh, **arrays))
        return st
