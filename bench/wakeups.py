"""Wake-ups per step in the co-simulation: context switches and CPU per step per process.

    python bench/wakeups.py              # Example 2, 3 s, K = 1, 5, 10 followers a process
    python bench/wakeups.py --strace     # also syscalls per step of one controller process (strace -c -f)

The followers' own counters (``FollowerStats``: process CPU and context switches of all threads
from getrusage, from arming to the end, shared out over the followers of a process) summed
over the followers, per control step. With ``--strace`` one controller process runs under
``strace -c -f`` (slower; its syscalls per step, start-up included).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np
from cosim import _isolate  # bench/cosim.py: free ports, generous timeouts
from fomuav_link.launch.run_cli import RunOptions, run_distributed
from fomuav_link.launch.swarm import with_fields

from fomuav_link.scenario import apply_overrides, load_scenario


def _strace_summary(path: Path, steps: int) -> str:
    rows = []
    total = 0
    for ln in path.read_text().splitlines():
        c = ln.split()
        if len(c) >= 5 and re.match(r"^\d", c[0]) and c[3].isdigit():
            if c[-1] == "total":
                total = int(c[3])
            else:
                rows.append((int(c[3]), c[-1]))
    top = ", ".join(f"{name} {n / steps:.1f}" for n, name in sorted(rows, reverse=True)[:6])
    return f"{total} syscalls, {total / steps:.1f} a step (start-up included); top per step: {top}"


def run_case(k: int, duration: float, strace: bool) -> list[str]:
    """One run: the followers' stepping CPU and context switches per step from their stats
    (``cpu_s - cpu_start_s``, ``ctx_switches - ctx_switches_start``: from arming to the end, all
    threads, the process's share per follower), summed over the followers."""
    sc = apply_overrides(load_scenario("example2"), duration=duration, switching="boundary")
    sc = _isolate(with_fields(sc, run={"followers_per_process": k}))
    steps = sc.clock.steps
    with tempfile.TemporaryDirectory(prefix="bench-wakeups-") as d:
        d = Path(d)
        target = f"controller {3}" if k == 1 else None

        def wrap(name: str) -> tuple[str, ...]:
            if strace and (name == target or (k > 1 and name.startswith("controllers 0,"))):
                return ("strace", "-f", "-c", "-o", str(d / "strace.txt"))
            return ()

        run = run_distributed(sc, d / "run", RunOptions(wrap=wrap), plots=False, csv=False)
        if run.supervision.status != "completed":
            return [f"| {k} | {run.supervision.status}: {run.supervision.message} |"]
        cpu = cs = 0.0
        procs = 0
        for f in sorted((d / "run" / "signals").glob("controller_*.npz")):
            with np.load(f) as z:
                st = json.loads(str(z["stats_json"]))
            cpu += st["cpu_s"] - st["cpu_start_s"]
            cs += st["ctx_switches"] - st["ctx_switches_start"]
            procs += 1.0 / st["process_members"]
        rtf = run.info.get("statistics", {}).get("totals", {}).get("real_time_factor")
        rows = [
            f"| {k} | {round(procs)} | {cs / steps:.1f} | {cs / steps / len(sc.followers):.2f} | "
            f"{cpu / steps * 1e3:.2f} | {rtf if rtf is None else f'{rtf:.2f}'} | {os.getloadavg()[0]:.1f} |"
        ]
        if strace and (d / "strace.txt").exists():
            rows.append(
                f"\nstrace -c -f, the process of follower 0/3 (K = {k}): {_strace_summary(d / 'strace.txt', steps)}\n"
            )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--ks", default="1,5,10")
    ap.add_argument("--strace", action="store_true", help="one process of each run under strace -c -f (slower)")
    args = ap.parse_args()
    print(f"## Wake-ups per control step, Example 2 ({args.duration:g} s, 100 Hz, lockstep)\n")
    print(
        "| followers / process | controller processes | followers: context switches / step | per follower "
        "| followers: CPU ms / step | real-time factor | load |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for k in (int(x) for x in args.ks.split(",")):
        print("\n".join(run_case(k, args.duration, args.strace)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
