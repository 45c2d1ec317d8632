"""Containment errors of followers from their (delayed) neighbour samples.

For follower ``i`` with follower neighbours ``j`` and leader neighbours ``k``::

    e_i  = sum_j a_ij (x_i - x_j) + leader_sign * sum_k b_ik (x_i - x_k)
    ev_i = sum_j a_ij (v_i - v_j) + leader_sign * sum_k b_ik (v_i - v_k)

``leader_sign = +1`` is the corrected error (SPEC 3.1), ``-1`` the article's printed (2.6).
The neighbour states are those evaluated at ``t - tau`` (``network.history``).

Arithmetic, exactly: ``e = 0``; for each sample in the given (neighbour) order, ``term = w *
(x_i - x_j)``, for a leader ``term = leader_sign * term``, then ``e = e + term``. One follower alone
(:func:`containment_errors`) and all followers through a :class:`SlotTable`
(:func:`slot_containment_errors`) perform the same operations element by element and agree bit
for bit.

Padding of the slot tables: followers with fewer neighbours than the table's width get slots with
``weight = 0``, ``valid = False`` and themselves as sender. The accumulation skips invalid slots
with ``where`` rather than adding ``0.0 * (x_i - x_i)``: adding zero would also be exact for finite
states (up to the sign of a zero), but not if a state were Inf/NaN, and never needs reasoning.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError
from .history import HistoryRing, query_time
from .topology import Topology

__all__ = [
    "ContainmentErrors",
    "containment_errors",
    "SlotTable",
    "build_slot_table",
    "slot_containment_errors",
    "slot_states",
]


class ContainmentErrors(NamedTuple):
    """Position error ``e`` (n, 3) m and velocity error ``ev`` (n, 3) m/s^a (weighted sums)."""

    e: np.ndarray
    ev: np.ndarray


def containment_errors(
    x_i: np.ndarray,
    v_i: np.ndarray,
    samples: Iterable[tuple[float | np.ndarray, bool, np.ndarray, np.ndarray]],
    leader_sign: float = 1.0,
) -> ContainmentErrors:
    """Errors of ``n`` followers (``x_i``, ``v_i`` (n, 3)) from ``samples``, an ordered sequence of
    ``(weight (n,) or scalar, is_leader, x_j (n, 3), v_j (n, 3))`` in the neighbour order."""
    x_i = np.asarray(x_i, dtype=np.float64)
    v_i = np.asarray(v_i, dtype=np.float64)
    if x_i.shape != v_i.shape or x_i.ndim != 2 or x_i.shape[1] != 3:
        raise ConfigError(f"x_i, v_i: must both have shape (n, 3), got {x_i.shape}, {v_i.shape}")
    e = np.zeros_like(x_i)
    ev = np.zeros_like(v_i)
    for s, (w, is_leader, x_j, v_j) in enumerate(samples):
        w = np.asarray(w, dtype=np.float64)
        if w.ndim == 1:
            w = w[:, None]
        elif w.ndim != 0:
            raise ConfigError(f"samples[{s}].weight: must be a scalar or (n,), got shape {w.shape}")
        te = w * (x_i - x_j)
        tv = w * (v_i - v_j)
        if is_leader:
            te = leader_sign * te
            tv = leader_sign * tv
        e = e + te
        ev = ev + tv
    return ContainmentErrors(e, ev)


@dataclass(frozen=True)
class SlotTable:
    """Neighbour slots of every follower, for the vectorised simulator.

    Row ``r`` is follower ``follower_ids[r]``; slot ``s`` its ``s``-th neighbour in
    ``Topology.neighbours`` order. ``sender`` (nf, S) global ids (the follower itself in padding),
    ``weight`` (nf, S) (0 in padding), ``is_leader`` (nf, S), ``delay_s`` (nf, S) s (0 in padding),
    ``valid`` (nf, S) bool.
    """

    follower_ids: tuple[int, ...]
    sender: np.ndarray
    weight: np.ndarray
    is_leader: np.ndarray
    delay_s: np.ndarray
    valid: np.ndarray

    @property
    def width(self) -> int:
        """Number of slots S (the largest in-degree)."""
        return self.sender.shape[1]


def build_slot_table(topology: Topology, follower_ids: Sequence[int] | None = None) -> SlotTable:
    """The slot table of ``follower_ids`` (default: all followers, in topology order)."""
    fids = tuple(topology.follower_ids if follower_ids is None else follower_ids)
    rows = [topology.neighbours(f) for f in fids]
    width = max((len(r) for r in rows), default=0)
    nf = len(fids)
    sender = np.repeat(np.array(fids, dtype=np.int64)[:, None], width, axis=1)
    weight = np.zeros((nf, width))
    is_leader = np.zeros((nf, width), dtype=bool)
    delay = np.zeros((nf, width))
    valid = np.zeros((nf, width), dtype=bool)
    for r, links in enumerate(rows):
        for s, ln in enumerate(links):
            sender[r, s] = ln.sender
            weight[r, s] = ln.weight
            is_leader[r, s] = ln.is_leader
            delay[r, s] = ln.delay_s
            valid[r, s] = True
    return SlotTable(fids, sender, weight, is_leader, delay, valid)


def slot_containment_errors(
    x_i: np.ndarray,
    v_i: np.ndarray,
    x_nb: np.ndarray,
    v_nb: np.ndarray,
    table: SlotTable,
    leader_sign: float = 1.0,
) -> ContainmentErrors:
    """Errors of all the table's followers: ``x_i``, ``v_i`` (nf, 3); neighbour states per slot
    ``x_nb``, ``v_nb`` (nf, S, 3) (anything finite in padded slots). Bit-identical, row by row, to
    :func:`containment_errors` with that follower's samples in slot order."""
    x_i = np.asarray(x_i, dtype=np.float64)
    v_i = np.asarray(v_i, dtype=np.float64)
    nf, width = table.sender.shape
    if x_i.shape != (nf, 3) or v_i.shape != (nf, 3):
        raise ConfigError(f"x_i, v_i: must have shape ({nf}, 3), got {x_i.shape}, {v_i.shape}")
    if np.shape(x_nb) != (nf, width, 3) or np.shape(v_nb) != (nf, width, 3):
        raise ConfigError(f"x_nb, v_nb: must have shape ({nf}, {width}, 3), got {np.shape(x_nb)}, {np.shape(v_nb)}")
    # every slot's terms at once (the same elementwise operations), then the sums in slot order
    w = table.weight[:, :, None]
    te = w * (x_i[:, None, :] - x_nb)
    tv = w * (v_i[:, None, :] - v_nb)
    if table.is_leader.any():
        lead = table.is_leader[:, :, None]
        te = np.where(lead, leader_sign * te, te)
        tv = np.where(lead, leader_sign * tv, tv)
    e = np.zeros_like(x_i)
    ev = np.zeros_like(v_i)
    full = table.valid.all(axis=0)
    for s in range(width):
        if full[s]:
            e = e + te[:, s]
            ev = ev + tv[:, s]
        else:
            ok = table.valid[:, s, None]
            e = np.where(ok, e + te[:, s], e)
            ev = np.where(ok, ev + tv[:, s], ev)
    return ContainmentErrors(e, ev)


def slot_states(ring: HistoryRing, table: SlotTable, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour states per slot for receivers at step ``k``: ``(x_nb, v_nb)`` (nf, S, 3), each
    slot's sender evaluated at :func:`~fomuav_link.network.history.query_time` ``(k, dt, delay)``
    from a :class:`HistoryRing` whose rows are global ids (padding reads the follower itself)."""
    nf, width = table.sender.shape
    t = np.array([[query_time(k, ring.dt, float(d)) for d in row] for row in table.delay_s]).reshape(nf, width)
    x, v = ring.at(table.sender.reshape(-1), t.reshape(-1))
    return x.reshape(nf, width, 3), v.reshape(nf, width, 3)
