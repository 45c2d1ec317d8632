"""Benchmark of the fractional core: cost per step of full vs soe memory, accuracy, pycaputo.

Run:  /work/venv/bin/python bench/fractional.py            (about 4-5 min on 2 idle cores)
      /work/venv/bin/python bench/fractional.py --quick    (smoke run, < 1 min)

Part 1 -- cost per step against history length, (10, 3) state.
    Problem: D^0.9 y = -y, y0 = 1 in every component, PIStepper (PECE,
    product trapezoid), h = 1e-3; exact y = E_0.9(-t^0.9) (pymittagleffler).
    soe: ONE continuous run of N_max steps; the cost per step is the mean over
         a window of W steps ENDING at each N (1e3, 1e4, 1e5, 1e6).
    full: for N <= 1e4 a run from scratch to N; for larger N the stepper is
         put in the state it would have at step N - W by set_state with the
         soe run's solution history (the records are f_j = -y_j), then W
         steps are timed. The error column is then the error in the window.
    Error: max |y - E_0.9(-t^0.9)| over all steps up to N (full, prefilled:
    over the window only).

Part 2 -- D^0.9 y = -y over [0, 600] s at h = 0.01 (60000 steps, one state):
    our PIStepper (soe and full) against pycaputo's PECE (full memory,
    corrector_iterations = 1, fixed step): wall time and max error against
    the Mittag-Leffler solution.

Part 3 -- the per-step calls of the controllers and leaders (``--hot`` runs
    only this part): RLIntegral.step of the adaptive laws (m_hat (10,), the
    NN weights (10, 3, 9)), RLIntegral.push of the surface's I^(1-a) e
    (10, 3) and (3,), CaputoDerivative.push of a leader (3,), GLStepper.step;
    dt = 0.01, horizon 60 s, soe unless stated. CPU time of this process
    (time.process_time), best of 7 runs of 2000 calls.
"""

from __future__ import annotations

import argparse
import platform
import time
from dataclasses import dataclass

import numpy as np
from pymittagleffler import mittag_leffler

from fomuav_link.fractional import CaputoDerivative, GLStepper, PIStepper, RLIntegral

A = 0.9


def exact(t: np.ndarray) -> np.ndarray:
    """E_a(-t^a) (real part; the imaginary part is zero for real arguments)."""
    return np.real(mittag_leffler(-(np.asarray(t, dtype=float) ** A), A, 1.0))


def rhs(t: float, y: np.ndarray) -> np.ndarray:
    return -y


@dataclass
class Row:
    memory: str
    n: int
    us_per_step: float
    err: float
    how: str


def soe_long_run(h: float, checkpoints: list[int], window: int, shape=(10, 3)):
    """One soe run to max(checkpoints); timing windows ending at each checkpoint."""
    s = PIStepper(A, h, np.ones(shape), rhs)
    n_max = max(checkpoints)
    y00 = np.empty(n_max + 1)
    y00[0] = 1.0
    starts = {c - window: c for c in checkpoints}
    t_start = {}
    rows = []
    for k in range(1, n_max + 1):
        if k - 1 in starts:
            t_start[starts[k - 1]] = time.perf_counter()
        y = s.step()
        y00[k] = y[4, 1]
        if k in t_start:
            dt_w = (time.perf_counter() - t_start[k]) / window
            err = float(np.max(np.abs(y00[1 : k + 1] - exact(np.arange(1, k + 1) * h))))
            rows.append(Row("soe", k, dt_w * 1e6, err, f"continuous run, last {window} steps"))
    assert np.all(y == y[0, 0]), "batch rows must be identical (same y0)"
    return rows, y00, s.n_exponentials


def full_at(h: float, n: int, window: int, y00: np.ndarray, scratch: bool, shape=(10, 3)) -> Row:
    """Full memory at history length n: from scratch (error over all steps) or prefilled."""
    s = PIStepper(A, h, np.ones(shape), rhs, memory="full")
    m = n - window
    first = []
    if scratch:
        first = [s.step()[4, 1] for _ in range(m)]
        how = f"run from scratch, last {window} steps"
    else:
        f = -y00[: m + 1]  # f_0 .. f_m of the soe run
        ones = np.ones(shape + (1,))
        pred = {"n": m, "records": (f[None, :m] * ones)[None]}
        corr = {"n": m, "records": np.stack([f[:m] * ones, f[1 : m + 1] * ones])}
        s.set_state({"n": m, "y": y00[m] * np.ones(shape), "f": f[m] * np.ones(shape), "histories": [corr, pred]})
        how = f"set_state at {m} from the soe history, {window} steps"
    t0 = time.perf_counter()
    ys = [s.step()[4, 1] for _ in range(window)]
    us = (time.perf_counter() - t0) / window * 1e6
    k0 = 1 if scratch else m + 1
    t = np.arange(k0, n + 1) * h
    err = float(np.max(np.abs(np.array(first + ys) - exact(t))))
    return Row("full", n, us, err, how)


def pycaputo_run(h: float, T: float):
    from pycaputo.controller import make_fixed_controller
    from pycaputo.derivatives import CaputoDerivative
    from pycaputo.events import StepCompleted
    from pycaputo.fode import caputo
    from pycaputo.stepping import evolve

    m = caputo.PECE(
        ds=(CaputoDerivative(A),),
        control=make_fixed_controller(h, tstart=0.0, tfinal=T),
        source=lambda t, y: -y,
        y0=(np.array([1.0]),),
        corrector_iterations=1,
    )
    t0 = time.perf_counter()
    ts, ys = [], []
    for ev in evolve(m, dtinit=h):
        if isinstance(ev, StepCompleted):
            ts.append(ev.t)
            ys.append(ev.y[0])
    wall = time.perf_counter() - t0
    ts, ys = np.array(ts[1:]), np.array(ys[1:])
    return wall, float(np.max(np.abs(ys - exact(ts)))), len(ts)


def ours_run(h: float, T: float, memory: str):
    n = int(round(T / h))
    s = PIStepper(A, h, 1.0, rhs, memory=memory)
    t0 = time.perf_counter()
    ys = np.array([s.step() for _ in range(n)])
    wall = time.perf_counter() - t0
    return wall, float(np.max(np.abs(ys - exact(np.arange(1, n + 1) * h)))), n, s.n_exponentials


HOT_CALLS = [
    (
        "RLIntegral(0.9).step, (10,) [m_hat law]",
        lambda: RLIntegral(A, 0.01, (10,), horizon=60.0),
        lambda o, x: o.step(x, x),
    ),
    (
        "RLIntegral(0.9).step, (10, 3) [a (n, 3) law]",
        lambda: RLIntegral(A, 0.01, (10, 3), horizon=60.0),
        lambda o, x: o.step(x, x),
    ),
    (
        "RLIntegral(0.9).step, (10, 3, 9) [NN weights]",
        lambda: RLIntegral(A, 0.01, (10, 3, 9), horizon=60.0),
        lambda o, x: o.step(x, x),
    ),
    (
        "RLIntegral(0.1).push, (10, 3) [surface, simulator]",
        lambda: RLIntegral(1 - A, 0.01, (10, 3), horizon=60.0),
        lambda o, x: o.push(x),
    ),
    (
        "RLIntegral(0.1).push, (3,) [surface, one follower]",
        lambda: RLIntegral(1 - A, 0.01, (3,), horizon=60.0),
        lambda o, x: o.push(x),
    ),
    (
        "CaputoDerivative(0.9).push, (3,) [leader]",
        lambda: CaputoDerivative(A, 0.01, (3,), horizon=60.0),
        lambda o, x: o.push(x),
    ),
    (
        "GLStepper(0.9).step, (10, 3)",
        lambda: GLStepper(A, 0.01, np.zeros((10, 3)), horizon=60.0),
        lambda o, x: o.step(x),
    ),
    (
        "RLIntegral(0.9, full).step, (10, 3), steps 1-2000",
        lambda: RLIntegral(A, 0.01, (10, 3), memory="full"),
        lambda o, x: o.step(x, x),
    ),
]


def hot_paths(calls: int = 2000, repeat: int = 7) -> list[str]:
    """Part 3: µs per call (CPU time, best of ``repeat`` fresh runs of ``calls`` calls)."""
    rows = ["| call | µs per call |", "|---|---:|"]
    for name, make, call in HOT_CALLS:
        best = float("inf")
        for _ in range(repeat):
            op = make()
            xs = np.random.default_rng(0).standard_normal((calls,) + op.shape)
            t0 = time.process_time()
            for i in range(calls):
                call(op, xs[i])
            best = min(best, (time.process_time() - t0) / calls * 1e6)
        rows.append(f"| {name} | {best:.1f} |")
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    p.add_argument("--hot", action="store_true", help="only part 3 (the controllers' per-step calls)")
    args = p.parse_args()
    if args.hot:
        print("## Part 3: per-step calls of the controllers and leaders (CPU µs per call)\n")
        print("\n".join(hot_paths()))
        return 0
    t_all = time.perf_counter()
    h = 1e-3
    checkpoints = [1000, 10_000, 100_000] if args.quick else [1000, 10_000, 100_000, 1_000_000]
    window = 500

    print(f"# fractional benchmark  ({platform.node()}, numpy {np.__version__})\n")
    print("## Part 1: cost per step vs history length, PIStepper, (10, 3) state, D^0.9 y = -y, h = 1e-3\n")
    rows, y00, L = soe_long_run(h, checkpoints, window)
    for n in checkpoints:
        w = 10 if n >= 1_000_000 else (50 if n >= 100_000 else window)
        rows.append(full_at(h, n, w, y00, scratch=n <= 10_000))
    print(f"soe: {L} exponentials per history (2 histories: predictor, corrector)\n")
    print("| memory | steps N | us/step at N | max error vs E_0.9 | how timed |")
    print("|---|---:|---:|---:|---|")
    for r in sorted(rows, key=lambda r: (r.memory != "full", r.n)):
        print(f"| {r.memory} | {r.n:.0e} | {r.us_per_step:.1f} | {r.err:.2e} | {r.how} |")
    soe = {r.n: r.us_per_step for r in rows if r.memory == "soe"}
    full = {r.n: r.us_per_step for r in rows if r.memory == "full"}
    n_hi = max(checkpoints)
    print(
        f"\nsoe cost ratio N={n_hi:.0e} / N=1e3: {soe[n_hi] / soe[1000]:.2f} (target <= 1.5); "
        f"full ratio: {full[n_hi] / full[1000]:.1f}"
    )

    T = 60.0 if args.quick else 600.0
    h2 = 0.01
    print(f"\n## Part 2: D^0.9 y = -y over [0, {T:g}] s, h = {h2}, one state\n")
    print("| solver | steps | wall s | max error vs E_0.9 |")
    print("|---|---:|---:|---:|")
    for mem in ("soe", "full"):
        wall, err, n, L2 = ours_run(h2, T, mem)
        extra = f", {L2} exp." if mem == "soe" else ""
        print(f"| fomuav PIStepper ({mem}{extra}) | {n} | {wall:.2f} | {err:.2e} |")
    wall, err, n = pycaputo_run(h2, T)
    print(f"| pycaputo 0.10 fode.caputo.PECE (full) | {n} | {wall:.2f} | {err:.2e} |")
    print("\n## Part 3: per-step calls of the controllers and leaders (CPU µs per call)\n")
    print("\n".join(hot_paths()))
    print(f"\ntotal bench time {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
