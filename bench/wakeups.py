"""Wake-ups per step in the co-simulation: context switches and CPU per step per process.

    python bench/wakeups.py              # Example 2, 3 s simulated, K = 1, 5, 10 followers a process
    python bench/wakeups.py --strace     # also syscalls per step of one follower process (strace -c -f)

Every process of the run is started under ``perf stat -e context-switches,task-clock`` (counts
of all its threads), so the counts are independent of the machine's load except for the
involuntary part; the table gives them per control step. With ``--strace`` the process hosting
follower 3 runs under ``strace -c -f`` instead (slower; syscall counts per step).
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
from pathlib import Path

from cosim import _isolate  # bench/cosim.py: free ports, generous timeouts
from fomuav_link.launch.run_cli import RunOptions, run_distributed
from fomuav_link.launch.swarm import with_fields

from fomuav_link.scenario import apply_overrides, load_scenario


def _perf(path: Path) -> tuple[float, float]:
    """(context switches, task-clock ms) from a ``perf stat -x,`` file."""
    cs = ms = float("nan")
    for line in path.read_text().splitlines():
        parts = line.split(",")
        if len(parts) > 2 and parts[2] == "context-switches":
            cs = float(parts[0])
        elif len(parts) > 2 and parts[2] == "task-clock":
            ms = float(parts[0])
    return cs, ms


def run_case(k: int, duration: float, strace: bool) -> list[str]:
    sc = apply_overrides(load_scenario("example2"), duration=duration, switching="boundary")
    sc = _isolate(with_fields(sc, run={"followers_per_process": k}))
    steps = sc.clock.steps
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-wakeups-") as d:
        d = Path(d)

        def wrap(name: str) -> tuple[str, ...]:
            safe = re.sub(r"[^A-Za-z0-9]+", "_", name)
            if strace and name.startswith("controller") and re.search(r"\b3\b", name.replace(",", " ")):
                return ("strace", "-f", "-c", "-o", str(d / f"strace_{safe}.txt"))
            return ("perf", "stat", "-x,", "-e", "context-switches,task-clock", "-o", str(d / f"perf_{safe}.txt"), "--")

        run = run_distributed(sc, d / "run", RunOptions(wrap=wrap), plots=False, csv=False)
        load = os.getloadavg()[0]
        if run.supervision.status != "completed":
            return [f"| {k} | {run.supervision.status}: {run.supervision.message} |"]
        tot_cs = tot_ms = 0.0
        per = {}
        for f in sorted(d.glob("perf_*.txt")):
            cs, ms = _perf(f)
            per[f.stem[5:]] = (cs, ms)
            tot_cs += cs
            tot_ms += ms
        ctl = [v for n, v in per.items() if n.startswith("controller")]
        veh = [v for n, v in per.items() if n.startswith("vehicle")]
        n_ctl = len(ctl)
        rows.append(
            f"| {k} | {len(per)} | {n_ctl} | {sum(c for c, _ in ctl) / steps:.1f} | "
            f"{sum(m for _, m in ctl) / steps:.2f} | {sum(c for c, _ in veh) / steps:.1f} | "
            f"{sum(m for _, m in veh) / steps:.2f} | {tot_cs / steps:.1f} | {tot_ms / steps:.2f} | {load:.1f} |"
        )
        for f in sorted(d.glob("strace_*.txt")):
            lines = f.read_text().splitlines()
            total = next((ln for ln in lines if ln.strip().endswith("total")), "")
            calls = [ln.split() for ln in lines if re.match(r"^\s*\d", ln)]
            top = sorted(((int(c[3]), c[-1]) for c in calls if len(c) >= 5 and c[3].isdigit()), reverse=True)[:6]
            rows.append(
                f"\nstrace -c -f of `{f.stem[7:]}` (K = {k}): {total.split()[2] if total else '?'} syscalls, "
                f"{int(total.split()[2]) / steps if total else float('nan'):.1f} a step; top: "
                + ", ".join(f"{name} {n / steps:.1f}/step" for n, name in top)
            )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--ks", default="1,5,10")
    ap.add_argument("--strace", action="store_true")
    args = ap.parse_args()
    print(f"## Wake-ups per control step, Example 2 ({args.duration:g} s, 100 Hz, lockstep)\n")
    print(
        "| followers / process | processes | controller processes | controllers: context switches / step "
        "| controllers: CPU ms / step | emulator: cs / step | emulator: CPU ms / step | all: cs / step "
        "| all: CPU ms / step | load |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for k in (int(x) for x in args.ks.split(",")):
        print("\n".join(run_case(k, args.duration, args.strace)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
