"""Realtime quality of a distributed run: late steps, deadline misses, step lag, transport latency.

Read after a ``realtime`` run from the logs (the emulator's ``vehicle_<i>_summary.json``: late steps,
deadline misses and the percentiles of every step's lag behind the wall clock; each controller's
stats: steps it skipped because the vehicle had moved on, late neighbour samples, zenoh latency).
The run is ``degraded`` when the share of late steps exceeds ``clock.max_late_share`` (default 1 %)
or the share of deadline misses exceeds ``clock.max_miss_share`` (default 0.1 %): its trajectory
was computed under a clock it could not keep, so it is not the run the scenario describes.

Definitions (one place; metrics.json ``realtime`` and report.md use them):

=======================  ==================================================================
 ``late_share``           max over vehicle processes of late steps / steps taken (a step
                          begun more than dt/10 after ``t0 + (k+1) dt``)
 ``miss_share``           max of the vehicles' deadline misses (begun more than dt late) and
                          the controllers' skipped steps, each / steps taken
 ``step_lag_s``           p50, p90, p99, max of how late the steps began, s (worst process)
 ``latency_s``            zenoh sample latency p50 / p99 / max over the followers, s
 ``late_neighbour_share`` late neighbour samples / (steps x followers)
=======================  ==================================================================
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from fomuav_link.scenario import Scenario

from .gather import load_npz

__all__ = ["RealtimeQuality", "realtime_quality"]


@dataclass
class RealtimeQuality:
    """The figures of the module docstring and the thresholds they were held to."""

    steps: int
    late_steps: int
    deadline_misses: int
    controller_skipped_steps: int
    late_share: float
    miss_share: float
    late_neighbour_share: float
    max_late_share: float
    max_miss_share: float
    step_lag_s: dict = field(default_factory=dict)
    latency_s: dict = field(default_factory=dict)

    @property
    def degraded(self) -> bool:
        return self.late_share > self.max_late_share or self.miss_share > self.max_miss_share

    def message(self) -> str:
        """One line with the figures (what made the run degraded first)."""
        lag = self.step_lag_s
        parts = [
            f"{100 * self.late_share:.1f} % of {self.steps} steps late (limit {100 * self.max_late_share:g} %)",
            f"{100 * self.miss_share:.2f} % deadline misses (limit {100 * self.max_miss_share:g} %)",
        ]
        if lag:
            parts.append(
                f"step lag p50 {1e3 * lag['p50']:.2f} ms, p99 {1e3 * lag['p99']:.2f} ms, max {1e3 * lag['max']:.1f} ms"
            )
        if self.latency_s:
            parts.append(f"zenoh latency p99 {1e3 * self.latency_s['p99']:.2f} ms")
        head = "real time degraded: " if self.degraded else "real time kept: "
        return head + ", ".join(parts)

    def to_dict(self) -> dict:
        return {**asdict(self), "degraded": self.degraded}


def realtime_quality(sc: Scenario, vehicles_dir: Path, signals_dir: Path) -> RealtimeQuality | None:
    """The realtime figures of a run directory, or None for a lockstep run or one without logs."""
    if sc.clock.mode != "realtime":
        return None
    late = miss = steps = 0
    late_share = miss_share = 0.0
    lag: dict = {}
    for i in sc.follower_ids:
        p = Path(vehicles_dir) / f"vehicle_{i}_summary.json"
        if not p.exists():
            continue
        v = json.loads(p.read_text())
        n = max(1, int(v.get("steps_done") or 0))
        steps = max(steps, n)
        late, miss = max(late, v.get("late_steps") or 0), max(miss, v.get("deadline_misses") or 0)
        late_share = max(late_share, (v.get("late_steps") or 0) / n)
        miss_share = max(miss_share, (v.get("deadline_misses") or 0) / n)
        vl = v.get("step_lag_s") or {}
        if vl and (not lag or vl["p99"] > lag["p99"]):
            lag = vl
    if not steps:
        return None
    skipped = late_nb = 0
    p50, p99, pmax = [], [], []
    for i in sc.follower_ids:
        d = load_npz(Path(signals_dir) / f"controller_{i}.npz")
        if d is None or "stats_json" not in d:
            continue
        st = json.loads(str(d["stats_json"]))
        n = max(1, int(st.get("steps_done") or 0))
        skipped = max(skipped, st.get("deadline_misses") or 0)
        miss_share = max(miss_share, (st.get("deadline_misses") or 0) / n)
        late_nb += st.get("late_neighbour_samples") or 0
        lat = st.get("latency") or {}
        if lat:
            p50.append(lat["p50"])
            p99.append(lat["p99"])
            pmax.append(lat["max"])
    latency = {"p50": sorted(p50)[len(p50) // 2], "p99": max(p99), "max": max(pmax)} if p99 else {}
    return RealtimeQuality(
        steps=steps,
        late_steps=int(late),
        deadline_misses=int(miss),
        controller_skipped_steps=int(skipped),
        late_share=late_share,
        miss_share=miss_share,
        late_neighbour_share=late_nb / (steps * len(sc.followers)),
        max_late_share=sc.clock.max_late_share,
        max_miss_share=sc.clock.max_miss_share,
        step_lag_s=lag,
        latency_s=latency,
    )
