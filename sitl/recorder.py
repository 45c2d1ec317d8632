"""Per-step float64 time series of the vehicles of one emulator process, and their summaries.

``vehicle_<i>.npz`` (one per vehicle, ``K`` = steps taken):

=============  ===========  ==================================================================
 key            shape        meaning
=============  ===========  ==================================================================
 t              (K+1,)       simulated time ``k * dt``, s
 x, v           (K+1, 3)     position m, a-order velocity m/s^a, NEU (the plant's float64)
 m_true         (K+1,)       true total mass, kg
 u_c            (K, 3)       commanded force applied over step k -> k+1 (setpoint as
                             received, hover in failsafe, 0 disarmed), N NEU
 u_applied      (K, 3)       actuator output at the end of the step (plant), N NEU
 saturated      (K, 3)       bool, axes saturated at the end of the step
 failsafe       (K,)         bool, step taken in failsafe
 armed          (K,)         bool
 dt             ()           control step, s
 param_k        (P,)         step from which each PARAM_SET on the vehicle took effect
 param_name     (P,)         its name (str)
 param_value    (P,)         the value stored
=============  ===========  ==================================================================

``vehicle_<i>_summary.json``: counters (see :meth:`Recorder.write`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fomuav_link.errors import OutputError
from fomuav_link.transport.safe_io import atomic_write, write_text

__all__ = ["Recorder"]


class Recorder:
    """Storage for ``n`` vehicles, preallocated for ``steps`` control steps (0: unknown; it grows
    by doubling either way)."""

    def __init__(self, n: int, steps: int, dt: float):
        steps = steps if steps > 0 else 1024
        self.n, self.steps, self.dt = n, steps, dt
        self.K = 0
        self.t = np.zeros(steps + 1)
        self.x = np.zeros((n, steps + 1, 3))
        self.v = np.zeros((n, steps + 1, 3))
        self.m_true = np.zeros((n, steps + 1))
        self.u_c = np.zeros((n, steps, 3))
        self.u_applied = np.zeros((n, steps, 3))
        self.saturated = np.zeros((n, steps, 3), dtype=bool)
        self.failsafe = np.zeros((n, steps), dtype=bool)
        self.armed = np.zeros((n, steps), dtype=bool)

    def initial(self, out) -> None:
        """Record the plant output at k = 0 (PlantOutput fields x, v, m_true)."""
        self.t[0] = 0.0
        self.x[:, 0], self.v[:, 0], self.m_true[:, 0] = out.x, out.v, out.m_true

    def _grow(self) -> None:
        new = 2 * self.steps
        for name in ("t", "x", "v", "m_true"):
            old = getattr(self, name)
            arr = np.zeros(old.shape[:-2] + (new + 1, 3) if old.ndim == 3 else old.shape[:-1] + (new + 1,), old.dtype)
            if old.ndim == 3:
                arr[:, : old.shape[1]] = old
            else:
                arr[..., : old.shape[-1]] = old
            setattr(self, name, arr)
        for name in ("u_c", "u_applied", "saturated", "failsafe", "armed"):
            old = getattr(self, name)
            shape = (self.n, new, 3) if old.ndim == 3 else (self.n, new)
            arr = np.zeros(shape, old.dtype)
            arr[:, : old.shape[1]] = old
            setattr(self, name, arr)
        self.steps = new

    def step(self, k: int, u_c: np.ndarray, out, failsafe, armed) -> None:
        """Record the step k -> k+1: command ``u_c`` (n, 3) and the plant output at k + 1."""
        if k >= self.steps:
            self._grow()
        self.u_c[:, k] = u_c
        self.u_applied[:, k] = out.u_applied
        self.saturated[:, k] = out.saturated
        self.failsafe[:, k] = failsafe
        self.armed[:, k] = armed
        self.t[k + 1] = (k + 1) * self.dt
        self.x[:, k + 1], self.v[:, k + 1], self.m_true[:, k + 1] = out.x, out.v, out.m_true
        self.K = k + 1

    def write(self, log_dir: Path, row: int, vehicle_id: int, summary: dict, param_events=()) -> None:
        """Write ``vehicle_<id>.npz`` and ``vehicle_<id>_summary.json`` for process row ``row``
        (atomically: temporary file then rename; OutputError naming the file, no temporary left)."""
        K = self.K
        try:
            log_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(log_dir, exc) from None
        arrays = dict(
            t=self.t[: K + 1],
            x=self.x[row, : K + 1],
            v=self.v[row, : K + 1],
            m_true=self.m_true[row, : K + 1],
            u_c=self.u_c[row, :K],
            u_applied=self.u_applied[row, :K],
            saturated=self.saturated[row, :K],
            failsafe=self.failsafe[row, :K],
            armed=self.armed[row, :K],
            dt=np.float64(self.dt),
            param_k=np.array([e[0] for e in param_events], dtype=np.int64),
            param_name=np.array([e[1] for e in param_events], dtype=str),
            param_value=np.array([e[2] for e in param_events], dtype=np.float64),
        )
        atomic_write(log_dir / f"vehicle_{vehicle_id}.npz", lambda fh: np.savez(fh, **arrays))
        write_text(log_dir / f"vehicle_{vehicle_id}_summary.json", json.dumps(summary, indent=2, sort_keys=True) + "\n")
