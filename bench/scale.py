"""Lockstep at scale: swarms of 32 and 100 UAVs, one process per follower against K followers a
process (``[run] followers_per_process``) and sharded emulators (``vehicle_processes = N``).

    python bench/scale.py              # 32 and 100 UAVs, 2 s simulated
    python bench/scale.py --quick      # 32 UAVs, 1 s

Each row: real-time factor while stepping (first to last follower step), start-up, processes,
and whether the trajectories equal ``fomuav sim --wire mavlink`` bit for bit. The machine is
shared: the load average is printed beside each row.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from cosim import _isolate  # bench/cosim.py: free ports, generous timeouts
from fomuav_link.launch.run_cli import run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link.scenario import apply_overrides
from fomuav_link.sim import simulate


def row(n_uav: int, k: int, vp, duration: float) -> str:
    sc = apply_overrides(swarm_scenario(n_uav - 2, 2, duration=duration), switching="boundary")
    sc = with_fields(sc, run={"followers_per_process": k, "vehicle_processes": vp})
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as d:
        t0 = time.monotonic()
        run = run_distributed(_isolate(sc), Path(d), plots=False, csv=False)
        wall = time.monotonic() - t0
    tot = run.info.get("statistics", {}).get("totals", {})
    same = "n/a"
    if run.supervision.status == "completed":
        ref = simulate(sc, wire="mavlink")
        same = str(run.result.x.tobytes() == ref.x.tobytes() and run.result.u_c.tobytes() == ref.u_c.tobytes())
    procs = len(run.supervision.outcomes)
    rtf = tot.get("real_time_factor")
    rtf_s = f"{rtf:.2f}" if isinstance(rtf, float) else "n/a"
    if run.supervision.status != "completed":  # what went wrong, with the lost processes' last lines
        lost = [o for o in run.supervision.outcomes if o.lost]
        print(f"<!-- {n_uav} UAVs, K={k}: {run.supervision.message} -->", file=sys.stderr)
        for o in lost:
            print(f"<!-- lost {o.name}: {o.reason}; {' | '.join(o.log_tail[-4:])} -->", file=sys.stderr)
    return (
        f"| {n_uav} | {k} | {vp} | {procs} | {run.supervision.status} | {rtf_s} | {run.supervision.start_s:.1f} | "
        f"{wall:.1f} | {same} | {load0:.1f} / {os.getloadavg()[0]:.1f} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    dur = 1.0 if args.quick else 2.0
    cases = [(32, 1, "one"), (32, 8, "one"), (32, 15, 2)]
    if not args.quick:
        cases += [(100, 10, "one"), (100, 25, 2), (100, 49, 2)]
    print(f"## Lockstep at scale ({dur:g} s simulated, Example 2 vehicles, 100 Hz, 10 plant substeps)\n")
    print(
        "| UAVs | followers / process | vehicle processes | processes | status | real-time factor | start-up s "
        "| wall s | == sim bit for bit | load before / after |"
    )
    print("|---:|---:|---|---:|---|---:|---:|---:|---|---|")
    for n, k, vp in cases:
        print(row(n, k, vp, dur), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
