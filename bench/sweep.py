"""A 100-point sweep of Example 2 against single `fomuav sim` runs, on this machine's cores.

    python bench/sweep.py                 # 10 x 10 points, 20 s simulated each, --jobs 2
    python bench/sweep.py --quick         # 2 x 2 points, 5 s each

Prints the wall time of the sweep, its wall time per point, the simulation wall time per point
(inside the workers) and the wall time of single `fomuav sim` runs of the same duration (the
subprocess, start-up included, and the simulation alone), measured in the same session.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    n, dur = (2, 5.0) if args.quick else (10, 20.0)
    fomuav = [sys.executable, "-m", "fomuav_link"]
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory(prefix="fomuav-bench-sweep-") as tmp:
        singles = []
        for i in range(3):
            t0 = time.perf_counter()
            out = Path(tmp) / f"sim{i}"
            subprocess.run([*fomuav, "sim", "example2", "--duration", str(dur), "--no-plots", "--quiet", "--out", str(out)],
                           check=True, capture_output=True)  # fmt: skip
            singles.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        cmd = [*fomuav, "sweep", "example2", "--duration", str(dur), "--vary", f"controller.k1=1:4:{n}",
               "--vary", f"network.delay=0.02:0.2:{n}", "--jobs", str(args.jobs), "--no-plots", "--quiet",
               "--out", str(Path(tmp) / "sweep")]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        sweep_wall = time.perf_counter() - t0
        data = json.loads((Path(tmp) / "sweep" / "sweep.json").read_text())
        sim_walls = [p["wall_s"] for p in data["points"] if isinstance(p["wall_s"], float)]
        statuses = [p["status"] for p in data["points"]]
    pts = n * n
    print("\n| what | value |\n|---|---:|")
    print(f"| points x simulated s | {pts} x {dur:g} |")
    print(f"| jobs | {args.jobs} |")
    print(f"| sweep wall (s), `fomuav sweep` process | {sweep_wall:.1f} |")
    print(f"| sweep wall per point (s) | {sweep_wall / pts:.2f} |")
    print(f"| simulation wall per point inside the workers, mean / max (s) | "
          f"{sum(sim_walls) / len(sim_walls):.2f} / {max(sim_walls):.2f} |")  # fmt: skip
    print(f"| single `fomuav sim` (process, start-up included), best of 3 (s) | {min(singles):.2f} |")
    print(f"| sweep wall per point / single `fomuav sim` | {sweep_wall / pts / min(singles):.2f} |")
    print(f"| points completed | {statuses.count('completed')} of {pts} (exit {proc.returncode}) |")
    print(f"\nload average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
