"""The ground plane under the vehicles of one plant, and their physical velocity.

After every plant step, :meth:`Ground.settle` puts a vehicle that ended below ``z`` back onto the
plane at rest: its fractional memory restarts there (the plant's ``restart``: a Caputo process
from a new initial time -- a vehicle resting on the ground has no memory of its flight). The
contact is inelastic with friction: a vehicle that was already resting keeps its x, y. Such a
vehicle is in ``contact`` (the flight state machine's landed detection reads it). It also keeps
the backward-difference velocity ``xdot = (x_k - x_{k-1}) / dt`` (m/s) that LOCAL_POSITION_NED
reports. ``z = None``: no ground (only the velocity is kept).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["Ground"]


class Ground:
    """Ground plane at height ``z`` m (NEU; None: none) under ``n`` vehicles stepped every ``dt`` s."""

    def __init__(self, z: float | None, n: int, dt: float):
        self.z = z
        self.dt = float(dt)
        self.contact = np.zeros(n, dtype=bool)
        self.xdot = np.zeros((n, 3))
        self._x_prev: np.ndarray | None = None

    def reset(self, out) -> None:
        """The plant's output at ``k = 0``."""
        self._x_prev = out.x.copy()
        self.contact[:] = False
        self.xdot[:] = 0.0

    def settle(self, plant, out):
        """The output of the step just taken with every vehicle below the plane put on it (the
        plant restarted there); updates ``contact`` and ``xdot``. Returns the (new) output."""
        if self.z is not None:
            below = out.x[:, 2] < self.z
            if below.any():
                x, v = out.x.copy(), out.v.copy()
                rows = np.flatnonzero(below)
                for r in rows:
                    if self.contact[r] and self._x_prev is not None:  # resting: friction holds x, y
                        x[r, :2] = self._x_prev[r, :2]
                    x[r, 2] = self.z
                    v[r] = 0.0
                plant.restart(rows, x[rows], v[rows])
                out = replace(out, x=x, v=v)
            self.contact[:] = below
        prev = self._x_prev if self._x_prev is not None else out.x
        self.xdot = (out.x - prev) / self.dt
        self._x_prev = out.x.copy()
        return out
