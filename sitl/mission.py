"""The mission protocol of one vehicle (PX4-NOTES section 7) and the waypoint list it flies in
AUTO.MISSION.

Upload: MISSION_COUNT -> the vehicle asks for each item with MISSION_REQUEST_INT (again every
0.25 s of wall time while it waits, giving up after 5 s of silence) -> MISSION_ITEM_INT (or
MISSION_ITEM) -> MISSION_ACK ACCEPTED; count 0 clears at once. Download: MISSION_REQUEST_LIST
-> MISSION_COUNT, then MISSION_REQUEST_INT / MISSION_REQUEST answered with MISSION_ITEM_INT /
MISSION_ITEM. MISSION_CLEAR_ALL clears; MISSION_SET_CURRENT picks the next item. Mission types
0 (mission), 1 (fence) and 2 (rally) are stored and served; only type 0 is flown.

Flying (:class:`MissionRunner`): NAV_WAYPOINT (16), NAV_TAKEOFF (22), NAV_LOITER_* (17, 18, 19),
NAV_LAND (21) and NAV_RETURN_TO_LAUNCH (20) in the frames GLOBAL (0, 5: AMSL), GLOBAL_RELATIVE_ALT
(3, 6: above ``sitl.home``) and LOCAL_NED (1); other items are skipped. A waypoint is reached
within NAV_ACC_RAD; then MISSION_ITEM_REACHED is sent and the next item becomes current. A LAND
item switches to LAND, an RTL item to RTL. MISSION_CURRENT (1 Hz and on change) carries seq,
total and mission_state (1 none, 2 not started, 3 active, 5 complete).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .telemetry import local_from_global

__all__ = ["MissionItem", "MissionRunner", "MissionServer"]

_NAV_POINT = (16, 17, 18, 19, 22)
_LAND, _RTL = 21, 20
_MSG_IDS = (39, 40, 41, 43, 44, 45, 47, 51, 73)
ACK_ACCEPTED, ACK_ERROR, ACK_NO_SPACE, ACK_INVALID_SEQUENCE = 0, 1, 4, 13
MAX_ITEMS = 1000


@dataclass(frozen=True)
class MissionItem:
    """MISSION_ITEM_INT fields as stored (x, y: degE7 for global frames, m*1e4 for local)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


class MissionRunner:
    """Waypoints of the stored mission as local points, and which one is current."""

    def __init__(self, home: tuple[float, float, float], radius: Callable[[], float]):
        self.home = home
        self._radius = radius
        self.items: list[MissionItem] = []
        self.seq = 0
        self.active = False
        self.finished = False
        self.reached: list[int] = []

    @property
    def valid(self) -> bool:
        return any(self._point(it) is not None or it.command in (_LAND, _RTL) for it in self.items)

    def load(self, items: list[MissionItem]) -> None:
        self.items = list(items)
        self.seq = next((it.seq for it in self.items if it.current), 0)
        self.active = self.finished = False

    def _point(self, it: MissionItem) -> np.ndarray | None:
        if it.command not in _NAV_POINT:
            return None
        if it.frame == 1:
            return np.array([it.x * 1e-4, it.y * 1e-4, -it.z])
        if it.frame in (0, 5, 3, 6):
            n, e = local_from_global(it.x * 1e-7, it.y * 1e-7, self.home)
            up = it.z - self.home[2] if it.frame in (0, 5) else it.z
            return np.array([n, e, up])
        return None

    @property
    def current_item(self) -> MissionItem | None:
        return self.items[self.seq] if 0 <= self.seq < len(self.items) else None

    @property
    def current_point(self) -> np.ndarray | None:
        it = self.current_item
        return None if it is None else self._point(it)

    def start(self, x) -> None:
        if self.finished or self.seq >= len(self.items):
            self.seq = 0
        self.active, self.finished = True, False
        self._skip()

    def _skip(self) -> None:
        while (
            self.current_item is not None
            and self.current_point is None
            and self.current_item.command not in (_LAND, _RTL)
        ):
            self.seq += 1
        if self.current_item is None:
            self.finished = True
            self.active = False

    def progress(self, x) -> int | None:
        """Advance past a reached waypoint; returns the seq reached, if any."""
        p = self.current_point
        if p is None or not self.active:
            return None
        if float(np.linalg.norm(np.asarray(x) - p)) < self._radius():
            done = self.seq
            self.reached.append(done)
            self.seq += 1
            self._skip()
            return done
        return None

    def state(self) -> int:
        if not self.items:
            return 1
        if self.finished:
            return 5
        return 3 if self.active else 2


class MissionServer:
    """Mission protocol of one vehicle (see the module docstring)."""

    def __init__(self, vehicle):
        self.v = vehicle
        self.plans: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self.runner = MissionRunner(vehicle.p.home, lambda: vehicle.flight.spec.acceptance_radius)
        self._upload: dict | None = None  # {type, count, items, addr, sysid, compid, last}
        self._last_current = None
        self.uploads = 0

    def handles(self, mid: int) -> bool:
        return mid in _MSG_IDS

    def _ack(self, r, result: int, mission_type: int) -> None:
        self.v.ep.send(self.v.ep.mav.mission_ack_encode(r.sysid, r.compid, result, mission_type), to=r.addr)

    def _request(self) -> None:
        u = self._upload
        seq = len(u["items"])
        self.v.ep.send(self.v.ep.mav.mission_request_int_encode(u["sysid"], u["compid"], seq, u["type"]), to=u["addr"])
        u["last"] = time.monotonic()

    def handle(self, r) -> None:
        m, mid, v = r.msg, r.msg_id, self.v
        if getattr(m, "target_system", v.p.system_id) not in (0, v.p.system_id):
            v.ep.reject("wrong_target")
            return
        mtype = int(getattr(m, "mission_type", 0))
        if mid == 44:  # MISSION_COUNT
            if mtype not in self.plans:
                self._ack(r, ACK_ERROR, mtype)
            elif m.count > MAX_ITEMS:
                self._ack(r, ACK_NO_SPACE, mtype)
            elif m.count == 0:
                self._store(mtype, [])
                self._ack(r, ACK_ACCEPTED, mtype)
            else:
                self._upload = {"type": mtype, "count": int(m.count), "items": [], "addr": r.addr}
                self._upload.update(sysid=r.sysid, compid=r.compid, started=time.monotonic())
                self._request()
        elif mid in (73, 39):  # MISSION_ITEM_INT / MISSION_ITEM
            u = self._upload
            if u is None or mtype != u["type"]:
                return
            if m.seq != len(u["items"]):
                return  # a repeat or out of order: the pending request is repeated
            if mid == 73:
                x, y = int(m.x), int(m.y)
            else:
                scale = 1e4 if m.frame == 1 else 1e7
                x, y = int(round(m.x * scale)), int(round(m.y * scale))
            params = (float(m.param1), float(m.param2), float(m.param3), float(m.param4))
            u["items"].append(
                MissionItem(
                    int(m.seq),
                    int(m.frame),
                    int(m.command),
                    int(m.current),
                    int(m.autocontinue),
                    params,
                    x,
                    y,
                    float(m.z),
                )
            )
            u["started"] = time.monotonic()
            if len(u["items"]) == u["count"]:
                self._store(u["type"], u["items"])
                self._upload = None
                self._ack(r, ACK_ACCEPTED, mtype)
                self.uploads += 1
            else:
                self._request()
        elif mid == 43:  # MISSION_REQUEST_LIST
            if mtype in self.plans:
                v.ep.send(v.ep.mav.mission_count_encode(r.sysid, r.compid, len(self.plans[mtype]), mtype), to=r.addr)
        elif mid in (51, 40):  # MISSION_REQUEST_INT / MISSION_REQUEST
            plan = self.plans.get(mtype, [])
            if not 0 <= m.seq < len(plan):
                self._ack(r, ACK_INVALID_SEQUENCE, mtype)
                return
            it = plan[m.seq]
            cur = int(mtype == 0 and it.seq == self.runner.seq)
            head = (r.sysid, r.compid, it.seq, it.frame, it.command, cur, it.autocontinue, *it.params)
            if mid == 51:
                msg = v.ep.mav.mission_item_int_encode(*head, it.x, it.y, it.z, mtype)
            else:
                scale = 1e-4 if it.frame == 1 else 1e-7
                msg = v.ep.mav.mission_item_encode(*head, it.x * scale, it.y * scale, it.z, mtype)
            v.ep.send(msg, to=r.addr)
        elif mid == 45:  # MISSION_CLEAR_ALL
            if mtype in self.plans:
                self._store(mtype, [])
            self._ack(r, ACK_ACCEPTED, mtype)
        elif mid == 41:  # MISSION_SET_CURRENT
            if 0 <= m.seq < len(self.runner.items):
                self.runner.seq = int(m.seq)
                self.runner.finished = False
                self.send_current()
        # MISSION_ACK (47) from a client ends its download: nothing to do

    def _store(self, mtype: int, items: list[MissionItem]) -> None:
        self.plans[mtype] = list(items)
        if mtype == 0:
            self.runner.load(items)
            self.send_current()

    def current_message(self):
        rn = self.runner
        total = len(rn.items) if rn.items else 65535
        mode = 1 if self.v.flight.mode.name in ("MISSION", "TAKEOFF", "LAND") else 2
        return self.v.ep.mav.mission_current_encode(min(rn.seq, 65535), total, rn.state(), mode)

    def send_current(self) -> None:
        self.v.ep.send(self.current_message())

    def tick(self) -> None:
        """Per step: MISSION_ITEM_REACHED for waypoints reached, MISSION_CURRENT on change."""
        rn = self.runner
        while rn.reached:
            self.v.ep.send(self.v.ep.mav.mission_item_reached_encode(rn.reached.pop(0)))
        key = (rn.seq, rn.state(), len(rn.items))
        if key != self._last_current:
            self._last_current = key
            if self.v.snapshot is not None:
                self.send_current()

    def housekeeping(self, now: float) -> None:
        """Repeat a pending item request every 0.25 s; drop an upload silent for 5 s."""
        u = self._upload
        if u is None:
            return
        if now - u["started"] > 5.0:
            self._upload = None
            self.v.status(4, "mission upload timed out")
        elif now - u["last"] > 0.25:
            self._request()
