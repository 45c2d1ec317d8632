"""Benchmark of the plant FMU: cost of a control step through fmpy against the Python plant, and
how closely the FMU plant follows the Python plant in the closed loop.

    python bench/fmu.py                 # step costs (n = 1 and n = 10, substeps 10 and 1)
    python bench/fmu.py --agreement     # + closed-loop agreement, Example 2 (12 s and 60 s)

Prints markdown tables (recorded in bench/results/fmu.md).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

# this file is named like the package it measures: keep its folder off the import path
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from fomuav_link.model.plant import FractionalPlant  # noqa: E402
from fomuav_link.scenario import apply_overrides, load_scenario  # noqa: E402
from fomuav_link.sim import simulate  # noqa: E402
from fmu.build import cached_fmu  # noqa: E402
from fmu.plant import FMUPlant  # noqa: E402


def _time_steps(plant, n: int, steps: int) -> float:
    """Mean wall time of plant.step, µs, over ``steps`` control steps after a reset."""
    plant.reset()
    rng = np.random.default_rng(0)
    u = rng.uniform(-2.0, 2.0, size=(steps, n, 3))
    u[..., 2] += 2.0 * 9.81 / 0.75
    t0 = time.perf_counter()
    for k in range(steps):
        plant.step(u[k], k)
    return (time.perf_counter() - t0) / steps * 1e6


def step_costs(path, steps: int) -> list[str]:
    rows = ["| n | substeps | memory | Python plant µs/step | FMU plant µs/step | FMU / Python |", "|---|---|---|---|---|---|"]
    for substeps in (10, 1):
        for memory in ("soe", "full"):
            if memory == "full" and substeps == 10:
                continue  # O(n^2): 1e4+ internal steps of full memory are not a fair per-step number
            sc = load_scenario("example2")
            sc = apply_overrides(sc, memory=memory, duration=steps * sc.clock.dt)
            sc = apply_overrides_clock(sc, substeps)
            for n in (1, 10):
                ids = list(range(n))
                py = _time_steps(FractionalPlant.from_scenario(sc, ids), n, steps)
                with FMUPlant(path, sc, ids) as fp:
                    fm = _time_steps(fp, n, steps)
                rows.append(f"| {n} | {substeps} | {memory} | {py:.0f} | {fm:.0f} | {fm / py:.2f} |")
    return rows


def apply_overrides_clock(sc, substeps: int):
    from fomuav_link.scenario import parse_scenario, scenario_to_dict

    data = scenario_to_dict(sc)
    data["clock"]["plant_substeps"] = substeps
    return parse_scenario(data)


def agreement(path, durations=(12.0, 60.0)) -> list[str]:
    rows = ["| switching | duration s | max \\|x_py - x_fmu\\| m | t where > 1e-9 m | py wall s | FMU wall s |", "|---|---|---|---|---|---|"]
    for switching in ("boundary", "sign"):
        for duration in durations:
            sc = apply_overrides(load_scenario("example2"), duration=duration, switching=switching)
            t0 = time.perf_counter()
            ref = simulate(sc)
            t1 = time.perf_counter()
            with FMUPlant(path, sc) as plant:
                got = simulate(sc, plant=plant)
            t2 = time.perf_counter()
            d = np.max(np.abs(ref.x - got.x), axis=(1, 2))
            over = np.flatnonzero(d > 1e-9)
            t_over = f"{over[0] * sc.clock.dt:.2f}" if len(over) else "never"
            rows.append(f"| {switching} | {duration:.0f} | {d.max():.2e} | {t_over} | {t1 - t0:.1f} | {t2 - t1:.1f} |")
    return rows


def amplification(duration=12.0, eps=1e-15) -> list[str]:
    """The Python simulator against itself with x0 of follower 0 moved by ``eps`` m."""
    from fomuav_link.scenario import parse_scenario, scenario_to_dict

    rows = ["| switching | perturbation m | max \\|dx\\| at 4 s | at 8 s | at 12 s |", "|---|---|---|---|---|"]
    for switching in ("boundary",):
        sc = apply_overrides(load_scenario("example2"), duration=duration, switching=switching)
        data = scenario_to_dict(sc)
        data["followers"][0]["x0"][0] += eps * 8  # a few ulps of 5.5 m
        pert = parse_scenario(data)
        a, b = simulate(sc), simulate(pert)
        d = np.max(np.abs(a.x - b.x), axis=(1, 2))
        k = [int(round(t / sc.clock.dt)) for t in (4.0, 8.0, 12.0)]
        rows.append(f"| {switching} | {abs(pert.followers[0].x0[0] - sc.followers[0].x0[0]):.1e} | "
                    f"{d[k[0]]:.1e} | {d[k[1]]:.1e} | {d[min(k[2], len(d) - 1)]:.1e} |")  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--agreement", action="store_true", help="also run the closed-loop comparisons (minutes)")
    ap.add_argument("--steps", type=int, default=300, help="control steps per cost measurement")
    args = ap.parse_args()
    path = cached_fmu("fractional")
    print(f"machine: {platform.machine()} {platform.processor() or ''} python {platform.python_version()}")
    print("\n".join(step_costs(path, args.steps)))
    if args.agreement:
        print()
        print("\n".join(agreement(path)))
        print()
        print("\n".join(amplification()))


if __name__ == "__main__":
    main()
