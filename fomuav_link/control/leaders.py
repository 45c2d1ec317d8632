"""Leaders: reference positions and their a-order velocities, step by step.

A leader's position ``x_L(t_k)`` comes from its :class:`TrajectorySpec`
(circle or polyline, scenario.py) at ``t_k = k dt``. Its a-order velocity
``v_alpha = D^a x_L`` (Caputo, what followers use in ``ev``) is computed online
from the sampled positions by ``fractional.CaputoDerivative`` (the L1 scheme:
position linear between samples), so the in-process simulator and the leader
processes of the distributed run, which both use this class, publish the same
numbers. At ``k = 0`` it is 0 (the Caputo derivative of a signal that has
not moved yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..fractional import CaputoDerivative
from ..scenario import Scenario, TrajectorySpec

__all__ = ["LeaderState", "Leader", "trajectory_position", "leaders_from_scenario"]


@dataclass(frozen=True)
class LeaderState:
    """A leader at one step: position ``x`` (3,) m and a-order velocity ``v_alpha`` (3,) m/s^a, NEU."""

    k: int
    x: np.ndarray
    v_alpha: np.ndarray


def trajectory_position(traj: TrajectorySpec, t: float) -> np.ndarray:
    """Position (3,) m, NEU, of a trajectory at time ``t`` s.

    ``circle``: ``(cx + r cos(w t + p), cy + r sin(w t + p), height)``;
    ``polyline``: linear between waypoints ``[t, x, y, z]``, held before the first and after the last.
    """
    if traj.kind == "circle":
        ang = traj.omega * t + traj.phase
        return np.array(
            [traj.center[0] + traj.radius * math.cos(ang), traj.center[1] + traj.radius * math.sin(ang), traj.height]
        )
    if traj.kind == "polyline":
        wp = np.asarray(traj.waypoints, dtype=np.float64)
        return np.array([np.interp(t, wp[:, 0], wp[:, j]) for j in (1, 2, 3)])
    raise ConfigError(f"trajectory.kind: must be 'circle' or 'polyline', got {traj.kind!r}")


class Leader:
    """One leader stepping through its trajectory.

    Args:
        trajectory: the reference.
        alpha: fractional order a of the velocity it publishes.
        dt: control step, s.
        memory, tol, horizon: memory of the online Caputo derivative.
    """

    def __init__(
        self,
        trajectory: TrajectorySpec,
        alpha: float,
        dt: float,
        memory: str = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        if not dt > 0:
            raise ConfigError(f"dt: must be > 0 s, got {dt}")
        self.trajectory, self.alpha, self.dt = trajectory, float(alpha), float(dt)
        self._deriv = CaputoDerivative(alpha, dt, (3,), memory=memory, tol=tol, horizon=horizon)
        self._last: LeaderState | None = None

    def reset(self) -> None:
        """Back to before step 0."""
        self._deriv.reset()
        self._last = None

    def step(self, k: int) -> LeaderState:
        """The state at step ``k``; steps come in order 0, 1, 2, ... (repeating the last is allowed)."""
        last = self._last
        if last is not None and k == last.k:
            return last
        expected = 0 if last is None else last.k + 1
        if k != expected:
            raise ConfigError(f"k: leader steps must come in order, expected {expected}, got {k}")
        x = trajectory_position(self.trajectory, k * self.dt)
        v = np.array(self._deriv.push(x), dtype=np.float64)
        self._last = LeaderState(k=k, x=x, v_alpha=v)
        return self._last

    def get_state(self) -> dict:
        last = self._last
        return {
            "deriv": self._deriv.get_state(),
            "last": None if last is None else (last.k, last.x.copy(), last.v_alpha.copy()),
        }

    def set_state(self, state: dict) -> None:
        self._deriv.set_state(state["deriv"])
        last = state["last"]
        self._last = (
            None if last is None else LeaderState(k=int(last[0]), x=np.array(last[1]), v_alpha=np.array(last[2]))
        )


def leaders_from_scenario(scenario: Scenario) -> list[Leader]:
    """The scenario's leaders, in id order, with the scenario's alpha, dt and memory (the
    simulator and the leader processes build them here, so they are the same objects)."""
    num = scenario.numerics
    return [
        Leader(
            ld.trajectory,
            scenario.model.alpha,
            scenario.clock.dt,
            memory=num.memory,
            tol=num.soe_tol,
            horizon=num.horizon(scenario.clock),
        )
        for ld in scenario.leaders
    ]
