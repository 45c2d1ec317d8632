"""Benchmark of the distributed co-simulation (``fomuav run``): real-time factors and real-time mode.

    python bench/cosim.py [--quick] [--sizes 4,12,24,32] [--rates 100,1000] [--profile]
    python bench/cosim.py --agreement sign|boundary [--agreement-duration 60]

Lockstep: Example 2 scaled to N UAVs (N - 2 followers, 2 leaders, controllers/swarm.py), at
100 Hz control (1 ms plant, 10 substeps, as Example 2) and 1 kHz control (1 ms plant), with the
vehicles in one emulator process and one process each. The real-time factor is simulated time
over the stepping wall time (first follower reading step 0 to the last follower reading the
final step; start-up is reported apart). Real time: Example 2 at 100 Hz, deadline misses of the
vehicles and controllers, step jitter and zenoh latency. ``--profile`` adds a cProfile of one
follower and of the emulator process of Example 2 (top functions by internal time;
the emulator through FOMUAV_SITL_PROFILE). Prints markdown tables; the author
records them in bench/results/cosim.md with the machine's load.
"""

from __future__ import annotations

import argparse
import os
import pstats
import random
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fomuav_link.launch.run_cli import RunOptions, run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link.scenario import apply_overrides, load_scenario


def _free_block(n: int) -> int:
    for _ in range(200):
        base = random.randrange(20000, 60000 - n)
        ok = True
        for p in range(base, base + n):
            for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
                with socket.socket(socket.AF_INET, kind) as s:
                    try:
                        s.bind(("127.0.0.1", p))
                    except OSError:
                        ok = False
            if not ok:
                break
        if ok:
            return base
    raise RuntimeError("no free port block")


def _isolate(sc):
    """Free ports; generous start-up and setpoint timeouts (a loaded machine must not trip the
    vehicles' lockstep failsafe, which would end the run)."""
    n = len(sc.followers) + len(sc.leaders)
    return with_fields(
        sc,
        sitl={"base_port": _free_block(n), "lockstep_timeout": 10.0},
        zenoh={"base_port": _free_block(n + 1)},
        run={"start_timeout": 300.0},
        vehicle={"setpoint_timeout": 10.0},
    )


def _run(sc, opt: RunOptions | None = None) -> dict:
    opt = opt or RunOptions()
    with tempfile.TemporaryDirectory(prefix="bench-cosim-") as d:
        t0 = time.monotonic()
        run = run_distributed(_isolate(sc), Path(d), opt, plots=False, csv=False)
        tot = run.info.get("statistics", {}).get("totals", {})
        load = os.getloadavg()[0]
        if run.supervision.status != "completed":
            print(
                f"<!-- {sc.name}: {run.supervision.status}: {run.supervision.message} -->", file=sys.stderr, flush=True
            )
        return {
            "status": run.supervision.status,
            "message": run.supervision.message,
            "start_s": run.supervision.start_s,
            "wall_s": time.monotonic() - t0,
            "load": load,
            "children_cpu_s": run.info.get("children_cpu_s"),
            **tot,
        }


def lockstep_table(sizes, rates, duration_100: float, duration_1k: float) -> list[str]:
    rows = [
        "| UAVs | control rate | vehicles | processes | real-time factor | ms / step | start-up s | load |",
        "|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for n in sizes:
        for rate in rates:
            dt = 1.0 / rate
            sc = swarm_scenario(
                n - 2,
                2,
                dt=dt,
                duration=duration_100 if rate == 100 else duration_1k,
                plant_substeps=10 if rate == 100 else 1,
            )
            for vp in ("one", "per-uav"):
                sc2 = with_fields(sc, run={"vehicle_processes": vp})
                nproc = (1 if vp == "one" else n - 2) + n
                r = _run(sc2)
                rtf = r.get("real_time_factor", float("nan"))
                ms = 1e3 * r.get("stepping_wall_s", float("nan")) / sc.clock.steps
                status = "" if r["status"] == "completed" else f" ({r['status']})"
                rows.append(
                    f"| {n} | {rate} Hz | {vp} | {nproc} | {rtf:.2f}{status} | {ms:.2f} | {r['start_s']:.1f} | {r['load']:.1f} |"
                )
                print(rows[-1], flush=True)
    return rows


def variants_table(duration: float) -> list[str]:
    """Example 2 at 100 Hz, one emulator: what the controller signals to the vehicles' tlogs cost,
    and CPU per step: all processes (start-up included) and the followers while stepping."""
    rows = [
        "| Example 2, 100 Hz | real-time factor | ms / step | CPU ms / step, all processes (incl. start-up) | "
        "CPU ms / step, 10 followers stepping | load |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    sc = apply_overrides(load_scenario("example2"), duration=duration)
    for label, opt in (
        ("signals every step (--signals-every 1)", RunOptions(signals_every=1)),
        ("signals every 10th step (default)", RunOptions()),
        ("no signals (--signals-every 0)", RunOptions(signals_every=0)),
    ):
        r = _run(sc, opt)
        ms = 1e3 * r.get("stepping_wall_s", float("nan")) / sc.clock.steps
        cpu_all = 1e3 * (r.get("children_cpu_s") or float("nan")) / sc.clock.steps
        cpu_f = 1e3 * r.get("followers_cpu_stepping_s", float("nan")) / sc.clock.steps
        rows.append(
            f"| {label} | {r.get('real_time_factor', float('nan')):.2f} | {ms:.2f} | {cpu_all:.2f} | "
            f"{cpu_f:.2f} | {r['load']:.1f} |"
        )
        print(rows[-1], flush=True)
    return rows


def realtime_table(duration: float) -> list[str]:
    rows = [
        "| scenario | vehicles | vehicle deadline misses | vehicle late steps | controller deadline misses | "
        "late neighbour samples | step jitter p50 / p99 ms | zenoh latency p50 / p99 ms | load |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    sc = apply_overrides(load_scenario("example2"), duration=duration, clock="realtime")
    for vp in ("one", "per-uav"):
        r = _run(with_fields(sc, run={"vehicle_processes": vp}))
        jit = r.get("step_jitter_s", {})
        steps = sc.clock.steps
        rows.append(
            f"| example2 {duration:g} s ({steps} steps) | {vp} | {r.get('vehicle_deadline_misses_max')} | "
            f"{r.get('vehicle_late_steps_max')} | {r.get('deadline_misses', 0):.0f} | {r.get('late_neighbour_samples', 0):.0f} | "
            f"{1e3 * jit.get('p50', float('nan')):.2f} / {1e3 * jit.get('p99', float('nan')):.2f} | "
            f"{1e3 * r.get('latency_p50_s', float('nan')):.2f} / {1e3 * r.get('latency_p99_s', float('nan')):.2f} | {r['load']:.1f} |"
        )
        print(rows[-1], flush=True)
    return rows


def _profile_rows(path: str, title: str, steps: int, top: int = 15) -> list[str]:
    st = pstats.Stats(path)
    rows = [
        f"{title} ({steps} steps, {st.total_tt:.2f} s in the process's main thread):",
        "",
        "| function | tottime s | per step us | cumtime s |",
        "|---|---:|---:|---:|",
    ]
    items = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    for (file, line, fn), (_cc, _nc, tt, ct, _callers) in items:
        rows.append(f"| {Path(file).name}:{line} {fn} | {tt:.3f} | {1e6 * tt / steps:.0f} | {ct:.3f} |")
    return rows + [""]


def profile_follower(duration: float, signals_every: int | None = None) -> list[str]:
    """cProfile of follower 4 and of the emulator process (FOMUAV_SITL_PROFILE) in situ."""
    sc = apply_overrides(load_scenario("example2"), duration=duration)
    with tempfile.TemporaryDirectory(prefix="bench-prof-") as d:
        pattern = str(Path(d) / "follower_{id}.prof")
        emu = str(Path(d) / "emulator_{pid}.prof")
        extra = {} if signals_every is None else {"signals_every": signals_every}
        opt = RunOptions(
            extra_controller_args=("--profile", pattern), env={**os.environ, "FOMUAV_SITL_PROFILE": emu}, **extra
        )
        run = run_distributed(_isolate(sc), Path(d) / "run", opt, plots=False, csv=False)
        rtf = run.info.get("statistics", {}).get("totals", {}).get("real_time_factor", float("nan"))
        rows = [f"Stepping at {rtf:.2f}x real time under both profilers (load {os.getloadavg()[0]:.1f}).", ""]
        rows += _profile_rows(pattern.format(id=4), "cProfile of follower 4 (Example 2)", sc.clock.steps)
        for p in sorted(Path(d).glob("emulator_*.prof")):
            rows += _profile_rows(str(p), "cProfile of the emulator process (10 vehicles)", sc.clock.steps)
        return rows


def agreement_table(switching: str, duration: float) -> list[str]:
    """Example 2 distributed (lockstep, Python plant) against the simulator, float32 wire and float64."""
    import numpy as np

    from fomuav_link.sim import simulate

    sc = apply_overrides(load_scenario("example2"), duration=duration, switching=switching)
    with tempfile.TemporaryDirectory(prefix="bench-agree-") as d:
        run = run_distributed(_isolate(sc), Path(d), plots=False, csv=False)
        if run.result is None or run.supervision.status != "completed":
            return [f"run failed: {run.supervision.message}"]
        rtf = run.info["statistics"]["totals"].get("real_time_factor", float("nan"))
        rows = [
            f"Example 2, {duration:g} s, {switching} switching, stepping at {rtf:.2f}x real time "
            f"(load {os.getloadavg()[0]:.1f}):",
            "",
            "| compared with | max abs(x_run - x_sim) m | at 10 s | at the end | max abs(m_hat) diff kg | max abs(u_c) diff N |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for wire in ("mavlink", "none"):
            ref = simulate(sc, wire=wire)
            dx = np.abs(run.result.x - ref.x).max(axis=(1, 2))
            k10 = min(len(dx) - 1, int(round(10.0 / sc.clock.dt)))
            rows.append(
                f"| sim --wire {wire} | {dx.max():.3g} | {dx[k10]:.3g} | {dx[-1]:.3g} | "
                f"{np.abs(run.result.m_hat - ref.m_hat).max():.3g} | {np.abs(run.result.u_c - ref.u_c).max():.3g} |"
            )
        return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 and 12 UAVs at 100 Hz only")
    ap.add_argument("--sizes", default="4,12,24,32")
    ap.add_argument("--rates", default="100,1000")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated s at 100 Hz (default 2)")
    ap.add_argument("--duration-1k", type=float, default=0.5, help="simulated s at 1 kHz (default 0.5)")
    ap.add_argument("--realtime-duration", type=float, default=5.0)
    ap.add_argument("--profile", action="store_true", help="cProfile of a follower and of the emulator")
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument("--skip-realtime", action="store_true")
    ap.add_argument(
        "--agreement",
        choices=("sign", "boundary"),
        default=None,
        help="only compare a full Example 2 run with the simulator (--agreement-duration s)",
    )
    ap.add_argument("--agreement-duration", type=float, default=60.0)
    a = ap.parse_args()
    sizes = [4, 12] if a.quick else [int(s) for s in a.sizes.split(",")]
    rates = [100] if a.quick else [int(r) for r in a.rates.split(",")]
    print(f"# fomuav run benchmark ({os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} at start)\n")
    if a.agreement:
        print("\n".join(["## Agreement with the simulator", ""] + agreement_table(a.agreement, a.agreement_duration)))
        return 0
    if not a.skip_lockstep:
        print("\n".join(["## Lockstep", ""] + lockstep_table(sizes, rates, a.duration, a.duration_1k) + [""]))
    if not a.skip_lockstep:
        print("\n".join(["## Signals to the tlog", ""] + variants_table(a.duration) + [""]))
    if not a.skip_realtime:
        print("\n".join(["## Real time (100 Hz)", ""] + realtime_table(a.realtime_duration) + [""]))
    if a.profile:
        print("\n".join(["## Where a follower's time goes", ""] + profile_follower(a.duration) + [""]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
