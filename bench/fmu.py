"""Benchmark of the plant FMU: cost of a control step through fmpy against the Python plant, and
how closely the FMU plant follows the Python plant (open and closed loop).

    python bench/fmu.py                 # step costs (n = 1, 10; substeps 1, 10; soe, full)
    python bench/fmu.py --python-only   # the Python plant's column only (no FMU build)
    python bench/fmu.py --agreement     # + open loop 60 s and closed loop 20 s / 60 s, sign and
                                        #   boundary switching, Example 2 (minutes)

Costs are CPU time of the calling process (``time.process_time``), the best of ``--repeat`` runs
of ``--steps`` control steps after a reset (the machine is shared: wall time would count the
other processes' turns); full memory's cost grows with the history, so its rows state the
number of internal steps timed. Prints markdown tables (recorded in bench/results/fmu.md).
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
from fomuav_link.fmu.build import cached_fmu  # noqa: E402
from fomuav_link.fmu.plant import FMUPlant  # noqa: E402

from fomuav_link.model.plant import FractionalPlant  # noqa: E402
from fomuav_link.scenario import apply_overrides, load_scenario  # noqa: E402
from fomuav_link.sim import simulate  # noqa: E402


def _time_steps(plant, n: int, steps: int, repeat: int) -> float:
    """Best CPU time of plant.step, µs per control step, over ``steps`` steps after a reset."""
    rng = np.random.default_rng(0)
    u = rng.uniform(-2.0, 2.0, size=(steps, n, 3))
    u[..., 2] += 2.0 * 9.81 / 0.75
    best = float("inf")
    for _ in range(repeat):
        plant.reset()
        t0 = time.process_time()
        for k in range(steps):
            plant.step(u[k], k)
        best = min(best, (time.process_time() - t0) / steps * 1e6)
    return best


def _scenario(memory: str, substeps: int, steps: int):
    from fomuav_link.scenario import parse_scenario, scenario_to_dict

    sc = load_scenario("example2")
    data = scenario_to_dict(apply_overrides(sc, memory=memory, duration=steps * sc.clock.dt))
    data["clock"]["plant_substeps"] = substeps
    return parse_scenario(data)


def step_costs(path, steps: int, repeat: int) -> list[str]:
    """The cost table: Python plant (and the FMU plant unless ``path`` is None)."""
    rows = [
        "| n | substeps | memory | internal steps timed | Python plant µs/step | FMU plant µs/step |",
        "|---|---|---|---|---|---|",
    ]
    for memory in ("soe", "full"):
        for substeps in (1, 10):
            for n in (1, 10):
                sc = _scenario(memory, substeps, steps)
                ids = list(range(n))
                py = _time_steps(FractionalPlant.from_scenario(sc, ids), n, steps, repeat)
                fm = "-"
                if path is not None:
                    with FMUPlant(path, sc, ids) as fp:
                        fm = f"{_time_steps(fp, n, steps, repeat):.0f}"
                rows.append(f"| {n} | {substeps} | {memory} | {steps * substeps} | {py:.0f} | {fm} |")
    return rows


def open_loop(path, duration: float = 60.0) -> str:
    """Example 2 vehicles, recorded PD inputs fed to both plants: max |x_py - x_fmu| over the run."""
    sc = apply_overrides(load_scenario("example2"), duration=duration)
    ids = list(range(len(sc.follower_ids)))
    py = FractionalPlant.from_scenario(sc, ids)
    worst_x = worst_v = 0.0
    with FMUPlant(path, sc, ids) as fp:
        a, _ = py.reset(), fp.reset()
        hold = a.x.copy()
        for k in range(sc.clock.steps):
            u = -2.0 * (a.x - hold) - 3.0 * a.v
            u[:, 2] = (u[:, 2] + 2.0 * 9.81) / 0.75
            a, b = py.step(u, k), fp.step(u, k)
            worst_x = max(worst_x, float(np.max(np.abs(a.x - b.x))))
            worst_v = max(worst_v, float(np.max(np.abs(a.v - b.v))))
    return (
        f"open loop {duration:.0f} s, {len(ids)} vehicles, soe, dt 10 ms x 10 substeps: "
        f"max |x_py - x_fmu| = {worst_x:.3g} m, max |v_py - v_fmu| = {worst_v:.3g}"
    )


def agreement(path, durations=(20.0, 60.0)) -> list[str]:
    """Closed loop, Example 2: simulate() with the FMU plant against the Python plant."""
    rows = [
        "| switching | duration s | max \\|x_py - x_fmu\\| m | bit-identical | t where > 1e-9 m | py wall s | FMU wall s |",
        "|---|---|---|---|---|---|---|",
    ]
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
            same = "yes" if np.array_equal(ref.x, got.x) and np.array_equal(ref.v, got.v) else "no"
            rows.append(
                f"| {switching} | {duration:.0f} | {d.max():.2e} | {same} | {t_over} | {t1 - t0:.1f} | {t2 - t1:.1f} |"
            )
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
        rows.append(
            f"| {switching} | {abs(pert.followers[0].x0[0] - sc.followers[0].x0[0]):.1e} | "
            f"{d[k[0]]:.1e} | {d[k[1]]:.1e} | {d[min(k[2], len(d) - 1)]:.1e} |"
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--agreement", action="store_true", help="also run the open/closed-loop comparisons (minutes)")
    ap.add_argument("--python-only", action="store_true", help="only the Python plant's costs (no FMU)")
    ap.add_argument("--steps", type=int, default=300, help="control steps per cost measurement")
    ap.add_argument("--repeat", type=int, default=5, help="runs per cost measurement (the best is kept)")
    args = ap.parse_args()
    path = None if args.python_only else cached_fmu("fractional")
    print(f"machine: {platform.machine()} {platform.processor() or ''} python {platform.python_version()}")
    print("\n".join(step_costs(path, args.steps, args.repeat)))
    if args.agreement and path is not None:
        print()
        print(open_loop(path))
        print()
        print("\n".join(agreement(path)))
        print()
        print("\n".join(amplification()))


if __name__ == "__main__":
    main()
