"""Benchmark of the in-process simulator: wall time and real-time factor.

    python bench/sim.py              # the full table (several minutes)
    python bench/sim.py --quick      # shorter runs, same rows
    python bench/sim.py --profile    # cProfile of Example 2 at 1 kHz, top functions by own time

Rows: Example 2 at dt = 1 ms and 10 ms (plant_substeps 1; and the scenario's own 10 ms / 10
substeps), soe against full memory; 10, 100 and 1000 followers at dt = 10 ms on generated chain
scenarios (two leaders as in Example 2). Full memory costs O(steps) a step, so its rows run a
shorter horizon (given in the table). Record the output in bench/results/sim.md.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import platform
import pstats
import time

from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.sim import simulate


def example2(duration: float, dt: float, substeps: int, memory: str):
    d = scenario_to_dict(apply_overrides(load_scenario("example2"), duration=duration, dt=dt, memory=memory))
    d["clock"]["plant_substeps"] = substeps
    return parse_scenario(d)


def chain_scenario(nf: int, duration: float, dt: float = 0.01):
    """Example 2's vehicle, leaders and gains with ``nf`` followers on a bidirectional chain; leader A
    heard by followers 0 and nf/2, leader B by nf/2 - 1 and nf - 1."""
    d = scenario_to_dict(apply_overrides(load_scenario("example2"), duration=duration, dt=dt))
    d["clock"]["plant_substeps"] = 1
    d["name"] = f"chain{nf}"
    d["followers"] = [
        {
            "id": i,
            "x0": [-6.0 + 12.0 * i / max(1, nf - 1), 3.0 - 6.0 * i / max(1, nf - 1), 1.0],
            "vehicle": d["followers"][0]["vehicle"],
        }
        for i in range(nf)
    ]
    la, lb = nf, nf + 1
    for ld, lid in zip(d["leaders"], (la, lb)):
        ld["id"] = lid
    links = []
    for i in range(nf):
        if i > 0:
            links.append({"sender": i - 1, "receiver": i})
        if i < nf - 1:
            links.append({"sender": i + 1, "receiver": i})
    half = nf // 2
    for s, r in ((la, 0), (la, half), (lb, max(0, half - 1)), (lb, nf - 1)):
        if {"sender": s, "receiver": r} not in links:
            links.append({"sender": s, "receiver": r})
    d["network"]["links"] = links
    return parse_scenario(d)


def run_row(label: str, sc) -> dict:
    t0 = time.perf_counter()
    r = simulate(sc)
    wall = time.perf_counter() - t0
    sim_t = r.steps * sc.clock.dt
    row = {
        "case": label,
        "followers": len(sc.followers),
        "dt_ms": sc.clock.dt * 1000,
        "substeps": sc.clock.plant_substeps,
        "memory": sc.numerics.memory,
        "sim_s": sim_t,
        "wall_s": wall,
        "rtf": sim_t / wall,
        "us_per_step": 1e6 * wall / max(1, r.steps),
        "status": r.status.value,
    }
    print(
        f"| {row['case']} | {row['followers']} | {row['dt_ms']:g} | {row['substeps']} | {row['memory']} | "
        f"{row['sim_s']:g} | {row['wall_s']:.1f} | {row['rtf']:.2f} | {row['us_per_step']:.0f} | {row['status']} |",
        flush=True,
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter horizons")
    ap.add_argument("--profile", action="store_true", help="profile Example 2 at 1 kHz instead")
    args = ap.parse_args()
    if args.profile:
        sc = example2(5.0, 0.001, 1, "soe")
        prof = cProfile.Profile()
        prof.enable()
        r = simulate(sc)
        prof.disable()
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(25)
        print(f"Example 2, 5 s at 1 kHz: {r.steps} steps, {r.info['wall_time_s']:.2f} s wall")
        print(buf.getvalue())
        return
    q = 0.25 if args.quick else 1.0
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, {time.strftime('%Y-%m-%d')}"
    )
    print(
        "| case | followers | dt (ms) | plant substeps | memory | simulated (s) | wall (s) | real-time factor | us/step | status |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    run_row("Example 2, 1 kHz", example2(60.0 * q, 0.001, 1, "soe"))
    run_row("Example 2, 1 kHz, full memory", example2(10.0 * q, 0.001, 1, "full"))
    run_row("Example 2, 100 Hz", example2(60.0 * q, 0.01, 1, "soe"))
    run_row("Example 2, 100 Hz, full memory", example2(60.0 * q, 0.01, 1, "full"))
    run_row("Example 2 as shipped (100 Hz, 1 ms plant)", example2(60.0 * q, 0.01, 10, "soe"))
    for nf in (10, 100, 1000):
        run_row(f"chain of {nf}", chain_scenario(nf, (60.0 if nf < 1000 else 10.0) * q))


if __name__ == "__main__":
    main()
