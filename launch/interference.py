"""Did anyone but the controllers act on the vehicles of a run? (status ``interfered``)

Read after a distributed run from its logs:

- each vehicle's summary (``vehicles/vehicle_<i>_summary.json``): ``peer_messages``, every sender
  (address, sysid, compid) with the kinds of message it had accepted (:mod:`fomuav_link.sitl.peers`),
  and ``refused_from``, the valid frames refused by signing (unsigned, bad signature, replayed,
  future timestamp) per address;
- each controller's stats (``signals/controller_<i>.npz``): the UDP port it sent from and what the
  vehicle's HEARTBEATs showed that it had not asked for (a disarm, a mode change).

A sender is the vehicle's controller when its UDP port is the one the controller recorded. Any
other sender is *foreign*. Interference is any of: a foreign sender that had a control message
accepted (setpoints, arm/disarm, mode, SET_MESSAGE_INTERVAL, anything not an observer kind), a
control message from a foreign address refused by signing, or an unexpected disarm or mode
change seen by a controller. Foreign senders that only observed (HEARTBEAT, REQUEST_MESSAGE, parameter reads...)
are listed as observers and do not make the run ``interfered``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from fomuav_link.scenario import Scenario
from fomuav_link.transport.message_kinds import is_control

from .gather import load_npz

__all__ = ["InterferenceEvent", "InterferenceReport", "find_interference"]


@dataclass(frozen=True)
class InterferenceEvent:
    """One finding: ``vehicle`` id, the ``peer`` (``"host:port"``, or ``"controller"`` for what a
    controller saw), its ``sysid``/``compid`` (-1 unknown), ``messages`` kind -> count, and
    ``how``: ``accepted``, ``refused: <reason>`` or ``seen by the controller``."""

    vehicle: int
    peer: str
    sysid: int
    compid: int
    messages: dict
    how: str

    def describe(self) -> str:
        if self.peer == "controller":
            return f"its controller saw: {', '.join(self.messages)}"
        what = ", ".join(f"{k} x{n}" for k, n in sorted(self.messages.items(), key=lambda kv: -kv[1]))
        who = self.peer if self.sysid < 0 else f"{self.peer} (sysid {self.sysid}, compid {self.compid})"
        return f"vehicle {self.vehicle}: {who} sent {what} ({self.how})"


@dataclass
class InterferenceReport:
    """All findings of a run: ``events`` (interference) and ``observers`` (foreign senders that
    only read the vehicle); ``unknown_controller``: vehicles whose controller's port is unknown."""

    events: list[InterferenceEvent] = field(default_factory=list)
    observers: list[InterferenceEvent] = field(default_factory=list)
    unknown_controller: list[int] = field(default_factory=list)

    @property
    def interfered(self) -> bool:
        return bool(self.events)

    def message(self, limit: int = 4) -> str:
        """One line naming the peers and their messages (the first ``limit`` findings)."""
        ordered = sorted(self.events, key=lambda e: e.peer == "controller")  # foreign senders first
        parts = [e.describe() for e in ordered[:limit]]
        if len(self.events) > limit:
            parts.append(f"and {len(self.events) - limit} more (processes.json)")
        return "interference: " + "; ".join(parts)

    def to_dict(self) -> dict:
        def rows(evs):
            return [e.__dict__ for e in evs]

        return {
            "interfered": self.interfered,
            "events": rows(self.events),
            "observers": rows(self.observers),
            "unknown_controller": self.unknown_controller,
        }


def _controller_link(signals_dir: Path, uav: int) -> dict | None:
    d = load_npz(signals_dir / f"controller_{uav}.npz")
    if d is None or "stats_json" not in d:
        return None
    return json.loads(str(d["stats_json"])).get("link") or None


def find_interference(sc: Scenario, vehicles_dir: Path, signals_dir: Path) -> InterferenceReport:
    """The interference findings of a run directory (see the module docstring)."""
    rep = InterferenceReport()
    for i in sc.follower_ids:
        link = _controller_link(Path(signals_dir), i)
        port = int(link.get("local_port") or 0) if link else 0
        for what in (link or {}).get("unexpected", []):
            rep.events.append(InterferenceEvent(i, "controller", -1, -1, {what: 1}, "seen by the controller"))
        p = Path(vehicles_dir) / f"vehicle_{i}_summary.json"
        if not p.exists():
            continue
        summary = json.loads(p.read_text())
        if not port:
            rep.unknown_controller.append(int(i))

        for peer in summary.get("peer_messages", []):
            if not port or peer["address"].endswith(f":{port}"):
                continue  # the controller (or no way to tell: listed in unknown_controller)
            msgs = peer["messages"]
            control = {k: n for k, n in msgs.items() if is_control(k)}
            ev = InterferenceEvent(i, peer["address"], peer["sysid"], peer["compid"], control or msgs, "accepted")
            (rep.events if control else rep.observers).append(ev)
        refused: dict[tuple[str, str], dict] = {}
        for r in summary.get("refused_from", []):
            if port and r["address"].endswith(f":{port}"):
                continue  # the controller's own frames: a bug of ours, not interference
            refused.setdefault((r["address"], r["reason"]), {})[r["message"]] = r["count"]
        for (address, reason), msgs in refused.items():
            control = {k: n for k, n in msgs.items() if is_control(k)}
            ev = InterferenceEvent(i, address, -1, -1, control or msgs, f"refused: {reason}")
            (rep.events if control else rep.observers).append(ev)
    return rep
