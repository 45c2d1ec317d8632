"""Building a :class:`~fomuav_link.results.RunResult` from the logs of a distributed run.

Sources (one run directory):

- ``vehicles/vehicle_<i>.npz`` (the emulator, float64 plant states): ``t``, ``x``, ``v``,
  ``m_true`` (K+1), ``u_applied``, ``saturated``, ``failsafe`` (K);
- ``signals/controller_<i>.npz`` (each follower process): ``e``, ``ev`` (K+1, 3), ``s``, ``nn``,
  ``u_c`` (K, 3), ``m_hat`` (K,);
- ``signals/leader_<k>.npz`` (each leader process): ``x``, ``v_alpha`` (K+1, 3); a missing or
  short leader log is recomputed from the scenario (the same Leader class).

The number of steps in the result is the fewest any vehicle took (an aborted run is cut there);
what a lost controller did not write is NaN. Hull distances and targets come from
:func:`fomuav_link.network.network_series`, the simulator's own function.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fomuav_link.control import leaders_from_scenario
from fomuav_link.errors import ProcessLost
from fomuav_link.network import network_series
from fomuav_link.results import RunResult, RunStatus
from fomuav_link.scenario import Scenario

__all__ = ["collect_result", "load_npz", "run_statistics"]


def load_npz(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of an npz file, or None if it does not exist."""
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _fit(arr: np.ndarray | None, n: int, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    out = np.full((n, *shape), np.nan if dtype == np.float64 else False, dtype=dtype)
    if arr is not None:
        m = min(n, arr.shape[0])
        out[:m] = arr[:m]
    return out


def collect_result(
    sc: Scenario,
    vehicles_dir: Path,
    signals_dir: Path,
    status: RunStatus | str,
    message: str = "",
    info: dict | None = None,
    absent: tuple[str, ...] = (),
) -> RunResult:
    """The RunResult of a distributed run from its logs (see the module docstring); ``absent``:
    the series the plant did not give (a swapped FMU's contract, RunResult.absent)."""

    fids, lids = sc.follower_ids, sc.leader_ids
    veh = {i: load_npz(Path(vehicles_dir) / f"vehicle_{i}.npz") for i in fids}
    ctl = {i: load_npz(Path(signals_dir) / f"controller_{i}.npz") for i in fids}
    missing = [i for i, v in veh.items() if v is None]
    if missing:
        raise ProcessLost(f"vehicle logs missing for vehicles {missing} in {vehicles_dir}")
    K = min(v["t"].shape[0] for v in veh.values()) - 1
    K1 = K + 1
    nl = len(lids)
    x = np.stack([_fit(veh[i]["x"], K1, (3,)) for i in fids], axis=1)
    v = np.stack([_fit(veh[i]["v"], K1, (3,)) for i in fids], axis=1)
    m_true = np.stack([_fit(veh[i]["m_true"], K1, ()) for i in fids], axis=1)
    u_applied = np.stack([_fit(veh[i]["u_applied"], K, (3,)) for i in fids], axis=1)
    saturated = np.stack([_fit(veh[i]["saturated"], K, (3,), bool) for i in fids], axis=1)
    failsafe = np.stack([_fit(veh[i].get("failsafe"), K, (), bool) for i in fids], axis=1)

    def sig(name: str, n: int, shape=(3,)) -> np.ndarray:
        return np.stack([_fit(None if ctl[i] is None else ctl[i][name], n, shape) for i in fids], axis=1)

    e, ev = sig("e", K1), sig("ev", K1)
    s, nn, u_c = sig("s", K), sig("nn", K), sig("u_c", K)
    m_hat = sig("m_hat", K, ())
    xl = np.full((K1, nl, 3), np.nan)
    vl = np.full((K1, nl, 3), np.nan)
    recompute = []
    for col, lid in enumerate(lids):
        d = load_npz(Path(signals_dir) / f"leader_{lid}.npz")
        if d is not None and d["x"].shape[0] >= K1 and np.all(np.isfinite(d["x"][:K1])):
            xl[:, col], vl[:, col] = d["x"][:K1], d["v_alpha"][:K1]
        else:
            recompute.append(col)
    if recompute:
        leaders = leaders_from_scenario(sc)
        for col in recompute:
            for k in range(K1):
                st = leaders[col].step(k)
                xl[k, col], vl[k, col] = st.x, st.v_alpha
    series = network_series(sc, x, xl)
    info = dict(info or {})
    info["failsafe_steps"] = {int(i): int(failsafe[:, r].sum()) for r, i in enumerate(fids)}
    info["missing_controller_logs"] = [int(i) for i in fids if ctl[i] is None]
    info["leaders_recomputed"] = [int(lids[c]) for c in recompute]
    return RunResult(
        scenario=sc,
        status=RunStatus(status),
        t=np.arange(K1) * sc.clock.dt,
        x=x,
        v=v,
        e=e,
        ev=ev,
        hull_distance=series.hull_distance,
        target=series.target,
        m_true=m_true,
        x_leaders=xl,
        v_leaders=vl,
        s=s,
        m_hat=m_hat,
        nn=nn,
        u_c=u_c,
        u_applied=u_applied,
        saturated=saturated,
        message=message,
        info=info,
        absent=absent,
    )


def _pct(a: np.ndarray) -> dict:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {}
    return {
        "mean": float(a.mean()),
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def run_statistics(sc: Scenario, vehicles_dir: Path, signals_dir: Path) -> dict:
    """Counters of a distributed run from its logs: per follower wall time blocked on the vehicle
    and on neighbours and computing (s), deadline misses and late neighbour samples (real time),
    transport latency (s); per vehicle process late steps and deadline misses; step-interval
    jitter (|interval - dt| of the followers' telemetry arrivals, s); the stepping wall time (first
    follower at step 0 to last follower at the final step, s) and its real-time factor."""
    import json

    out: dict = {"followers": {}, "vehicles": {}}
    intervals = []
    lat = []
    first, last = [], []
    for i in sc.follower_ids:
        d = load_npz(Path(signals_dir) / f"controller_{i}.npz")
        if d is None:
            continue
        if np.isfinite(d["step_wall"][0]) and np.isfinite(d["step_wall"][-1]):
            first.append(d["step_wall"][0])
            last.append(d["step_wall"][-1])
        st = json.loads(str(d["stats_json"]))
        out["followers"][int(i)] = {
            k: st.get(k)
            for k in (
                "status",
                "steps_done",
                "wait_vehicle_s",
                "wait_neighbours_s",
                "compute_s",
                "deadline_misses",
                "late_neighbour_samples",
                "callback_errors",
                "inbox_gaps",
                "batch_size",
                "latency",
                "cpu_start_s",
                "cpu_s",
            )
        }
        w = d["step_wall"]
        intervals.append(np.diff(w[np.isfinite(w)]))
        if st.get("latency"):
            lat.append(st["latency"])
    for i in sc.follower_ids:
        p = Path(vehicles_dir) / f"vehicle_{i}_summary.json"
        if p.exists():
            v = json.loads(p.read_text())
            out["vehicles"][int(i)] = {
                k: v.get(k)
                for k in (
                    "steps_done",
                    "late_steps",
                    "deadline_misses",
                    "failsafe_entries",
                    "failsafe_steps",
                    "rejected_total",
                    "setpoints_accepted",
                )
            }
    fol = out["followers"].values()
    tot = {
        k: float(sum((f.get(k) or 0) for f in fol))
        for k in (
            "wait_vehicle_s",
            "wait_neighbours_s",
            "compute_s",
            "deadline_misses",
            "late_neighbour_samples",
            "callback_errors",
            "cpu_start_s",
            "cpu_s",
        )
    }
    tot["followers_cpu_stepping_s"] = tot.pop("cpu_s") - tot.pop("cpu_start_s")
    if intervals:
        iv = np.concatenate(intervals)
        tot["step_interval_s"] = _pct(iv)
        tot["step_jitter_s"] = _pct(np.abs(iv - sc.clock.dt))
    if lat:
        tot["latency_p50_s"] = float(np.median([x["p50"] for x in lat]))
        tot["latency_p99_s"] = float(max(x["p99"] for x in lat))
        tot["latency_max_s"] = float(max(x["max"] for x in lat))
    veh = out["vehicles"].values()
    tot["vehicle_deadline_misses_max"] = max((v.get("deadline_misses") or 0) for v in veh) if veh else 0
    tot["vehicle_late_steps_max"] = max((v.get("late_steps") or 0) for v in veh) if veh else 0
    tot["failsafe_steps"] = sum((v.get("failsafe_steps") or 0) for v in veh)
    if first and len(last) == len(sc.follower_ids):
        # from the first follower reading step 0 to the last one reading the final step
        tot["stepping_wall_s"] = float(max(last) - min(first))
        tot["real_time_factor"] = sc.clock.steps * sc.clock.dt / tot["stepping_wall_s"]
    out["totals"] = tot
    return out
