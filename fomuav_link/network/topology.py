"""The communication graph: who hears whom, with which weight and delay.

Followers ``F`` and leaders ``L`` carry global ids (followers first). A directed link ``j -> i``
means follower ``i`` receives ``j``'s state, with weight ``a_ij`` (``j`` a follower) or ``b_ik``
(``j = k`` a leader) and a delay ``tau`` s. Matrices are indexed by position in
``follower_ids``/``leader_ids``:

    A  (nf, nf)  A[i, j] = a_ij           B (nf, nl)  B[i, k] = b_ik
    L1 = diag(A 1) - A + diag(B 1)        L2 = -B
    target(x_L) = -L1^{-1} L2 x_L         (nf, 3), the static containment target

Assumption 4.1 of the article: every follower has a directed path from some leader. Then ``L1``
is a nonsingular M-matrix, ``-L1^{-1} L2`` is row-stochastic and non-negative, and every target
row is a convex combination of the leaders (inside their convex hull). :class:`Topology` checks
the assumption at construction and raises :class:`TopologyError` naming the followers no leader
reaches.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, TopologyError
from ..scenario import Scenario

__all__ = ["Link", "Topology"]


@dataclass(frozen=True)
class Link:
    """One incoming link of a follower: ``sender`` global id, ``weight`` (> 0), ``delay_s`` (>= 0 s),
    ``is_leader`` (the sender is a leader, so ``weight`` is a ``b_ik``)."""

    sender: int
    weight: float
    delay_s: float
    is_leader: bool


class Topology:
    """A checked communication graph.

    Args:
        follower_ids: global ids of the followers (matrix row/column order).
        leader_ids: global ids of the leaders (column order of ``B``).
        incoming: for each follower id, its incoming links (any order; stored sorted by sender).
    """

    def __init__(self, follower_ids: Sequence[int], leader_ids: Sequence[int], incoming: Mapping[int, Sequence[Link]]):
        self.follower_ids = tuple(int(i) for i in follower_ids)
        self.leader_ids = tuple(int(i) for i in leader_ids)
        if not self.follower_ids or not self.leader_ids:
            raise TopologyError("a topology needs at least one follower and one leader")
        ids = self.follower_ids + self.leader_ids
        if len(set(ids)) != len(ids):
            raise TopologyError(
                f"follower and leader ids must be distinct, got {list(self.follower_ids)}, {list(self.leader_ids)}"
            )
        unknown = sorted(set(incoming) - set(self.follower_ids))
        if unknown:
            raise TopologyError(f"incoming: links to {unknown}, which are not followers")
        self._fpos = {f: i for i, f in enumerate(self.follower_ids)}
        self._lpos = {ld: i for i, ld in enumerate(self.leader_ids)}
        self._incoming: dict[int, tuple[Link, ...]] = {}
        for fid in self.follower_ids:
            links = tuple(sorted(incoming.get(fid, ()), key=lambda ln: ln.sender))
            for ln in links:
                self._check_link(fid, ln)
            senders = [ln.sender for ln in links]
            if len(set(senders)) != len(senders):
                raise TopologyError(
                    f"follower {fid}: duplicate links from {sorted(s for s in set(senders) if senders.count(s) > 1)}"
                )
            self._incoming[fid] = links
        nf, nl = len(self.follower_ids), len(self.leader_ids)
        self.A = np.zeros((nf, nf))
        self.B = np.zeros((nf, nl))
        for fid, links in self._incoming.items():
            for ln in links:
                if ln.is_leader:
                    self.B[self._fpos[fid], self._lpos[ln.sender]] = ln.weight
                else:
                    self.A[self._fpos[fid], self._fpos[ln.sender]] = ln.weight
        self.L1 = np.diag(self.A.sum(axis=1)) - self.A + np.diag(self.B.sum(axis=1))
        self.L2 = -self.B
        self._check_reachability()

    def _check_link(self, fid: int, ln: Link) -> None:
        if ln.sender == fid:
            raise TopologyError(f"follower {fid}: a follower cannot listen to itself")
        if ln.is_leader and ln.sender not in self._lpos:
            raise TopologyError(f"follower {fid}: link from {ln.sender} is marked as a leader but is not one")
        if not ln.is_leader and ln.sender not in self._fpos:
            raise TopologyError(
                f"follower {fid}: link from {ln.sender}, which is neither a follower nor marked a leader"
            )
        if not (np.isfinite(ln.weight) and ln.weight > 0):
            raise TopologyError(f"follower {fid}: link from {ln.sender} needs a finite weight > 0, got {ln.weight}")
        if not (np.isfinite(ln.delay_s) and ln.delay_s >= 0):
            raise TopologyError(f"follower {fid}: link from {ln.sender} needs a finite delay >= 0 s, got {ln.delay_s}")

    def _check_reachability(self) -> None:
        # followers each leader's information reaches, following links sender -> receiver
        hears: dict[int, list[int]] = {s: [] for s in self.follower_ids + self.leader_ids}
        for fid, links in self._incoming.items():
            for ln in links:
                hears[ln.sender].append(fid)
        reached: set[int] = set()
        frontier = list(self.leader_ids)
        while frontier:
            node = frontier.pop()
            for nxt in hears[node]:
                if nxt not in reached:
                    reached.add(nxt)
                    frontier.append(nxt)
        missing = [f for f in self.follower_ids if f not in reached]
        if missing:
            raise TopologyError(
                f"Assumption 4.1 violated: follower(s) {missing} have no directed path from any leader "
                f"{list(self.leader_ids)}; add links so every follower hears a leader directly or through followers"
            )

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Topology:
        """The scenario's network (its per-link delays resolved against the default)."""
        leaders = set(scenario.leader_ids)
        incoming: dict[int, list[Link]] = {f: [] for f in scenario.follower_ids}
        for spec in scenario.network.links:
            incoming[spec.receiver].append(
                Link(
                    sender=spec.sender,
                    weight=spec.weight,
                    delay_s=scenario.network.link_delay(spec),
                    is_leader=spec.sender in leaders,
                )
            )
        return cls(scenario.follower_ids, scenario.leader_ids, incoming)

    # ------------------------------------------------------------------ queries

    @property
    def nf(self) -> int:
        """Number of followers."""
        return len(self.follower_ids)

    @property
    def nl(self) -> int:
        """Number of leaders."""
        return len(self.leader_ids)

    def neighbours(self, follower_id: int) -> tuple[Link, ...]:
        """Incoming links of ``follower_id``, sorted by sender id (followers before leaders when
        leaders carry the larger ids, as in scenarios)."""
        try:
            return self._incoming[follower_id]
        except KeyError:
            raise ConfigError(
                f"follower_id: {follower_id} is not a follower (followers are {list(self.follower_ids)})"
            ) from None

    @property
    def max_delay(self) -> float:
        """Largest link delay, s (0 if there are no links)."""
        return max((ln.delay_s for links in self._incoming.values() for ln in links), default=0.0)

    @staticmethod
    def delay_steps(link: Link, dt: float) -> float:
        """The link's delay in control steps, ``delay_s / dt`` (a float; an integer when the delay
        is a whole number of steps)."""
        if not (dt > 0):
            raise ConfigError(f"dt: must be > 0 s, got {dt}")
        return link.delay_s / dt

    def target(self, x_leaders: np.ndarray) -> np.ndarray:
        """The static containment target ``-L1^{-1} L2 x_L``: ``(nf, 3)`` m for leader positions
        ``x_leaders`` ``(nl, 3)`` m (in ``leader_ids`` order)."""
        xl = np.asarray(x_leaders, dtype=np.float64)
        if xl.ndim != 2 or xl.shape[0] != self.nl:
            raise ConfigError(f"x_leaders: must have shape ({self.nl}, d), got {xl.shape}")
        return np.linalg.solve(self.L1, -self.L2 @ xl)

    def convex_weights(self) -> np.ndarray:
        """``-L1^{-1} L2`` (nf, nl): each follower's target as weights of the leaders (rows sum to 1)."""
        return np.linalg.solve(self.L1, -self.L2)

    # ------------------------------------------------------------------ drawing data

    def edges(self) -> list[tuple[int, int, float, float, bool]]:
        """Every link as ``(sender, receiver, weight, delay_s, is_leader)``, by receiver then sender."""
        return [
            (ln.sender, fid, ln.weight, ln.delay_s, ln.is_leader)
            for fid in self.follower_ids
            for ln in self._incoming[fid]
        ]

    def to_dot(self, name: str = "network") -> str:
        """The graph in Graphviz DOT: leaders as boxes, followers as circles, edges sender -> receiver
        labelled with weight and delay."""
        lines = [f'digraph "{name}" {{', "  rankdir=LR;"]
        for ld in self.leader_ids:
            lines.append(f'  {ld} [shape=box, label="L{ld}"];')
        for f in self.follower_ids:
            lines.append(f'  {f} [shape=circle, label="F{f}"];')
        for s, r, w, d, _ in self.edges():
            lines.append(f'  {s} -> {r} [label="{w:g} / {d * 1000:g} ms"];')
        lines.append("}")
        return "\n".join(lines) + "\n"
