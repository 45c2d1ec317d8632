"""What a run's recorded states say about the network: hull distances and static targets.

Derived after a run from the recorded positions (the simulator and the distributed run's
gathering both call :func:`network_series`, so both results carry the same derived numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario import Scenario
from .hull import hull_distance
from .topology import Topology

__all__ = ["NetworkSeries", "network_series"]


@dataclass(frozen=True)
class NetworkSeries:
    """``hull_distance`` (K+1, nf) m of each follower to the leaders' convex hull (NaN where the
    state is not finite); ``target`` (K+1, nf, 3) m, the static containment targets
    ``-L1^-1 L2 x_L``."""

    hull_distance: np.ndarray
    target: np.ndarray


def network_series(scenario: Scenario, x: np.ndarray, x_leaders: np.ndarray) -> NetworkSeries:
    """From follower positions x (K+1, nf, 3) m and leader positions x_leaders (K+1, nl, 3) m."""
    topo = Topology.from_scenario(scenario)
    weights = topo.convex_weights()  # (nf, nl)
    target = np.einsum("fl,kld->kfd", weights, x_leaders)
    dist = np.full(x.shape[:2], np.nan)
    for k in range(x.shape[0]):
        if np.all(np.isfinite(x[k])):
            dist[k] = hull_distance(x[k], x_leaders[k])
    return NetworkSeries(dist, target)
