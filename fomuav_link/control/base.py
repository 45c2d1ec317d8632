"""The follower controller contract (the factory that picks a law is :mod:`.factory`).

A controller serves ``n`` followers at once (vectorised; the in-process
simulator uses ``n = 10``, a controller process ``n = 1``) and must give
bit-identical numbers for a follower whatever ``n`` is: elementwise numpy
across vehicles, reductions along the last axis only (docs/ARCHITECTURE.md).

Per control step ``k`` (``t = k dt``), the caller passes the containment
errors it computed with the controller's ``leader_sign`` and gets the
commanded force back::

    out = ctrl.step(k, e, ev, x, v)      # k = 0, 1, 2, ... in order
    out.u_c                              # (n, 3) N, NEU, to the actuator

A controller's memory (fractional integrals, adaptive estimates) is reset by
``reset()`` and copied bit-identically by ``get_state()`` / ``set_state()``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["ControlOutput", "Controller"]


@dataclass(frozen=True)
class ControlOutput:
    """One control step for ``n`` followers.

    Attributes:
        u_c: commanded force, (n, 3) N, NEU (before effectiveness, bias and saturation).
        s: sliding variable, (n, 3) (units of e: m; ev and I^(1-a) e are folded in).
        m_hat: mass estimate used in this step, (n,) kg.
        nn: neural compensation ``W_hat^T Phi``, (n, 3) N (zeros when the NN is off).
    """

    u_c: np.ndarray
    s: np.ndarray
    m_hat: np.ndarray
    nn: np.ndarray


class Controller(Protocol):
    """What every follower controller provides."""

    n: int
    leader_sign: int  # +1: e uses x_i - x_k for leaders (corrected); -1: as printed (2.6)

    def reset(self) -> None:
        """Back to the state before step 0."""

    def step(self, k: int, e: np.ndarray, ev: np.ndarray, x: np.ndarray, v: np.ndarray) -> ControlOutput:
        """Control at step ``k``: containment errors e (n, 3) m, ev (n, 3) m/s^a, own state
        x (n, 3) m, v (n, 3) m/s^a -> ControlOutput."""

    def get_state(self) -> dict:
        """A deep copy of the memory (arrays), for set_state."""

    def set_state(self, state: dict) -> None:
        """Restore a state from get_state (bit-identical continuation)."""
