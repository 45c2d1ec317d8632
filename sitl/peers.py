"""Who talked to a vehicle, and what they asked of it: the per-peer ledger of one vehicle.

Every message a vehicle accepts (valid frame, signature good when signing is on) is noted under
its sender -- UDP address, system id, component id -- as a *kind*: the message name, or for
COMMAND_LONG / COMMAND_INT the command (``arm``, ``disarm``, ``set_message_interval``,
``do_set_mode``, ``command_<id>``...). The vehicle's summary (``vehicle_<i>_summary.json``,
``peer_messages``) lists them, so that a run can tell whether anyone other than the vehicle's
controller acted on it (:mod:`fomuav_link.launch.interference`).

Kinds, and which of them only *observe* the vehicle (HEARTBEAT, parameter reads,
REQUEST_MESSAGE...) rather than act on it, are defined in :mod:`fomuav_link.transport.message_kinds`.

The ledger is bounded: at most ``max_peers`` senders are kept (the rest are counted in
``untracked``), whatever a flood of spoofed addresses does.
"""

from __future__ import annotations

from collections import Counter

__all__ = ["PeerLedger"]


class PeerLedger:
    """Message kinds per sender ``(host, port, sysid, compid)``, at most ``max_peers`` senders."""

    def __init__(self, max_peers: int = 64):
        self.max_peers = int(max_peers)
        self.peers: dict[tuple[str, int, int, int], Counter[str]] = {}
        self.untracked = 0

    def note(self, addr: tuple[str, int], sysid: int, compid: int, kind: str) -> None:
        """Count one message of ``kind`` from this sender."""
        key = (addr[0], int(addr[1]), int(sysid), int(compid))
        c = self.peers.get(key)
        if c is None:
            if len(self.peers) >= self.max_peers:
                self.untracked += 1
                return
            c = self.peers[key] = Counter()
        c[kind] += 1

    def to_list(self) -> list[dict]:
        """The ledger as JSON-ready rows: address ``"host:port"``, sysid, compid, messages."""
        return [
            {"address": f"{h}:{p}", "sysid": s, "compid": c, "messages": dict(sorted(n.items()))}
            for (h, p, s, c), n in self.peers.items()
        ]
