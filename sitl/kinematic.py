"""A leader as a MAVLink vehicle: its state is its trajectory (kinematic), so results do not
change, but a ground station sees it like any other vehicle (system id ``id + 1``, component 1,
HEARTBEAT armed in OFFBOARD, LOCAL_POSITION_NED with dx/dt, DEBUG_VECT ``v_alpha``,
GLOBAL_POSITION_INT, GPS_RAW_INT, ...) and it has its own ``vehicle_<id>.tlog``.

Bind mode: it listens on ``host:port`` and answers whoever writes to it; every frame it sends is
logged even when nobody listens (the tlog is complete). Commands that would fly it are DENIED;
requests, intervals and parameters work as on a follower. Used by the leader process
(``controllers/leader.py``) at each of its steps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fomuav_link.scenario import Scenario
from fomuav_link.timebase import time_boot_ms
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint
from fomuav_link.transport.px4_modes import Mode
from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US, TlogWriter

from .telemetry import VehicleSnapshot
from .vehicle import VehicleEndpoint, VehicleParams

__all__ = ["KinematicVehicle"]


class KinematicVehicle:
    """The MAVLink vehicle of leader ``uav`` of ``scenario`` (no I/O before :meth:`open`).

    Args:
        scenario: the resolved scenario (``sitl.home``, ``clock.dt``).
        uav: the leader's global id (system id ``uav + 1``).
        bind: (host, port) to listen on.
        log_dir: where ``vehicle_<uav>.tlog`` goes.
        lockstep: tlog stamps are the lockstep epoch plus simulated time (else the wall clock).
    """

    def __init__(self, scenario: Scenario, uav: int, bind: tuple[str, int], log_dir: Path, lockstep: bool = True):
        dt = scenario.clock.dt
        self.dt = dt
        self.k = 0
        params = VehicleParams(
            vehicle_id=int(uav),
            m_u=scenario.vehicle.m_u,
            g=scenario.model.g,
            max_thrust=scenario.vehicle.max_thrust,
            dt=dt,
            home=scenario.sitl.home,
            epoch_us=LOCKSTEP_EPOCH_US,
            lockstep=lockstep,
            alpha=scenario.model.alpha,
            boot_mode=Mode.OFFBOARD,
            kinematic=True,
        )
        clock = (lambda: LOCKSTEP_EPOCH_US + int(round(self.k * dt * 1e6))) if lockstep else None
        self.ep = MavlinkEndpoint(
            params.system_id,
            1,
            bind=bind,
            peer_timeout=scenario.sitl.peer_timeout,
            tlog=TlogWriter(Path(log_dir) / f"vehicle_{uav}.tlog"),
            clock_us=clock,
            log_unsent=True,
        )
        self.vehicle = VehicleEndpoint(params, self.ep)
        self.vehicle.periods[251] = 0  # no NAMED_VALUE_FLOAT m_true: a leader has no plant
        self._x_prev: np.ndarray | None = None

    def open(self) -> KinematicVehicle:
        self.ep.open()
        return self

    def close(self) -> None:
        self.ep.close()

    def __enter__(self) -> KinematicVehicle:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def step(self, k: int, x: np.ndarray, v_alpha: np.ndarray) -> None:
        """Answer what came in, then enter step ``k`` at position ``x`` (3,) m with a-order
        velocity ``v_alpha`` (3,) NEU: the due telemetry goes out (and into the tlog)."""
        self.k = k
        self.vehicle.handle(self.ep.receive(), k)
        x = np.asarray(x, dtype=float)
        xdot = np.zeros(3) if self._x_prev is None else (x - self._x_prev) / self.dt
        self._x_prev = x.copy()
        snap = VehicleSnapshot(
            k,
            time_boot_ms(k, self.dt),
            x,
            np.asarray(v_alpha, dtype=float),
            float("nan"),
            np.zeros(3),
            True,
            False,
            xdot,
        )
        self.vehicle.begin_step(snap)
