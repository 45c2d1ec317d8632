"""The compiled fractional kernel against the numpy reference, side by side in one process.

    python bench/kernel.py            # every part (a few minutes)
    python bench/kernel.py --quick    # shorter runs, same rows

Each row runs the same work twice, once on the numpy reference (inside
``fractional._ckernel.numpy_reference()``) and once on the C kernel, interleaved, best of a few
repeats, CPU time of this process (``time.process_time``): the ratio is the number to trust on
a shared machine. The outputs of the two are compared bit for bit in every row.

Parts: (1) the controllers' and leaders' per-step operator calls; (2) the plant step
(``FractionalPlant.step``); (3) C kernel cost per step against history length (1e3 .. 1e6
steps); (4) the in-process simulator on Example 2 at 1 kHz and 100 Hz.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import time

import numpy as np
from sim import example2  # bench/sim.py (this folder is on sys.path when run as a script)

from fomuav_link.fractional import CaputoDerivative, RLIntegral
from fomuav_link.fractional._ckernel import kernel_status, numpy_reference
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.sim import simulate

A = 0.9


def _ctx(ref: bool):
    return numpy_reference() if ref else contextlib.nullcontext()


def _best(fn, repeat: int) -> tuple[float, float, object]:
    """(best numpy CPU s, best C CPU s, (numpy result, C result)) of fn() -> (seconds, result)."""
    best = {True: float("inf"), False: float("inf")}
    res = {}
    for _ in range(repeat):
        for ref in (True, False):
            with _ctx(ref):
                t, r = fn()
            best[ref] = min(best[ref], t)
            res[ref] = r
    return best[True], best[False], (res[True], res[False])


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


HOT = [
    ("RLIntegral(0.9).step, (10,) [m_hat law]", lambda: RLIntegral(A, 0.01, (10,), horizon=60.0), "step"),
    ("RLIntegral(0.9).step, (1,) [m_hat law, one follower]", lambda: RLIntegral(A, 0.01, (1,), horizon=60.0), "step"),
    ("RLIntegral(0.9).step, (10, 3, 9) [NN weights]", lambda: RLIntegral(A, 0.01, (10, 3, 9), horizon=60.0), "step"),
    (
        "RLIntegral(0.1).push, (10, 3) [surface, simulator]",
        lambda: RLIntegral(1 - A, 0.01, (10, 3), horizon=60.0),
        "push",
    ),
    (
        "RLIntegral(0.1).push, (1, 3) [surface, one follower]",
        lambda: RLIntegral(1 - A, 0.01, (1, 3), horizon=60.0),
        "push",
    ),
    ("CaputoDerivative(0.9).push, (3,) [leader]", lambda: CaputoDerivative(A, 0.01, (3,), horizon=60.0), "push"),
    ("RLIntegral(0.9, full).step, (10, 3), steps 1-2000", lambda: RLIntegral(A, 0.01, (10, 3), memory="full"), "step"),
]


def part_hot(calls: int, repeat: int) -> list[str]:
    rows = ["| call | numpy µs | C µs | speed-up | bit-identical |", "|---|---:|---:|---:|---|"]
    for name, make, kind in HOT:

        def run(make=make, kind=kind):
            op = make()
            xs = np.random.default_rng(0).standard_normal((calls,) + op.shape)
            out = []
            t0 = time.process_time()
            if kind == "step":
                for i in range(calls):
                    out.append(op.step(xs[i], xs[i]))
            else:
                for i in range(calls):
                    out.append(op.push(xs[i]))
            return (time.process_time() - t0) / calls, out

        tn, tc, (rn, rc) = _best(run, repeat)
        rows.append(f"| {name} | {tn * 1e6:.1f} | {tc * 1e6:.1f} | {tn / tc:.1f}x | {_same(rn, rc)} |")
    return rows


def part_plant(steps: int, repeat: int) -> list[str]:
    rows = [
        "| n | substeps | memory | numpy µs/step | C µs/step | speed-up | bit-identical |",
        "|---|---|---|---:|---:|---:|---|",
    ]
    for memory in ("soe", "full"):
        for n in (1, 10):
            for sub in (1, 10):
                sc = example2(60.0, 0.01, sub, memory)
                ids = sc.follower_ids[:n]

                n_steps = steps if memory == "soe" else min(steps, 200)  # full memory grows O(k) a step

                def run(sc=sc, ids=ids, n_steps=n_steps):
                    p = FractionalPlant.from_scenario(sc, ids)
                    p.reset()
                    u = np.tile([0.3, -0.2, 18.0], (len(ids), 1))
                    xs = []
                    t0 = time.process_time()
                    for k in range(n_steps):
                        xs.append(p.step(u, k).x)
                    return (time.process_time() - t0) / n_steps, xs

                tn, tc, (rn, rc) = _best(run, repeat)
                rows.append(
                    f"| {n} | {sub} | {memory} | {tn * 1e6:.0f} | {tc * 1e6:.0f} | {tn / tc:.1f}x | {_same(rn, rc)} |"
                )
    return rows


def part_flat(checkpoints: list[int], window: int = 100, rounds: int = 7) -> list[str]:
    """C kernel: one RLIntegral (10, 3) soe per checkpoint N, each first run to N steps; then CPU
    µs per step measured round-robin over the operators (``rounds`` windows of ``window`` steps
    each, the best per operator), so every N sees the same machine state."""
    horizon = checkpoints[-1] * 1e-3 + 1.0
    x = np.random.default_rng(1).standard_normal((10, 3))
    ops = []
    for cp in checkpoints:
        op = RLIntegral(A, 1e-3, (10, 3), horizon=horizon)
        for _ in range(cp):
            op.step(x, x)
        ops.append(op)
    best = [float("inf")] * len(ops)
    for _ in range(rounds):
        for i, op in enumerate(ops):
            t0 = time.process_time()
            for _ in range(window):
                op.step(x, x)
            best[i] = min(best[i], (time.process_time() - t0) / window * 1e6)
    rows = ["| steps N | C µs/step at N |", "|---:|---:|"]
    rows += [f"| {cp:.0e} | {b:.2f} |" for cp, b in zip(checkpoints, best, strict=True)]
    rows.append("")
    rows.append(f"ratio N={checkpoints[-1]:.0e} / N={checkpoints[0]:.0e}: {best[-1] / best[0]:.2f}")
    return rows


def part_sim(seconds: float, repeat: int) -> list[str]:
    rows = [
        "| case | simulated s | numpy CPU s | C CPU s | numpy x real time | C x real time | µs/step C | bit-identical |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for label, dt, sub in (("Example 2, 1 kHz (1 ms plant)", 0.001, 1), ("Example 2, 100 Hz (1 substep)", 0.01, 1),
                           ("Example 2 as shipped (100 Hz, 10 substeps)", 0.01, 10)):  # fmt: skip
        sc = example2(seconds, dt, sub, "soe")

        def run(sc=sc):
            t0 = time.process_time()  # CPU time of this (single-threaded) simulation: less load-dependent
            r = simulate(sc)
            return time.process_time() - t0, (r.x,)

        tn, tc, (rn, rc) = _best(run, repeat)
        steps = round(seconds / dt)
        rows.append(
            f"| {label} | {seconds:g} | {tn:.2f} | {tc:.2f} | {seconds / tn:.1f} | {seconds / tc:.1f} | "
            f"{tc / steps * 1e6:.0f} | {_same(rn, rc)} |"
        )
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--parts", default="1234", help="which parts to run, e.g. 14")
    args = p.parse_args()
    print(f"## kernel benchmark ({platform.node()}, {kernel_status()})\n")
    print(f"load average before: {os.getloadavg()}\n")
    if "1" in args.parts:
        print("### Part 1: operator calls (CPU µs per call, best of 3 interleaved)\n")
        print("\n".join(part_hot(500 if args.quick else 2000, 3)) + "\n")
    if "2" in args.parts:
        print("### Part 2: FractionalPlant.step, Example 2 vehicles (CPU µs per control step)\n")
        print("\n".join(part_plant(200 if args.quick else 1000, 3)) + "\n")
    if "3" in args.parts:
        print("### Part 3: C kernel cost per step vs history length, RLIntegral(0.9) (10, 3), h = 1 ms\n")
        print(
            "\n".join(part_flat([1000, 10_000, 100_000] if args.quick else [1000, 10_000, 100_000, 1_000_000])) + "\n"
        )
    if "4" in args.parts:
        print("### Part 4: in-process simulator, Example 2 (CPU s of the run, best of 2 interleaved)\n")
        print("\n".join(part_sim(2.0 if args.quick else 10.0, 2)) + "\n")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
