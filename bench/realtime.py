"""Real-time quality of the main job: `fomuav run example2 --clock realtime`, several runs.

    python bench/realtime.py                         # 5 runs of 10 s, this installation
    python bench/realtime.py --runs 2 --duration 60  # the issue's 60 s case
    python bench/realtime.py --python /tmp/oldvenv/bin/python --label before
        # A/B: runs alternate between this interpreter and another installation (e.g. an older
        # commit installed in its own venv), so that both see the same minutes of the machine

Each run is the command a user types (a subprocess ``python -m fomuav_link run ...``); the
figures come from the run's metrics.json (``realtime``: the vehicles' late-step and
deadline-miss shares, the controllers' skipped steps, the step-lag percentiles, zenoh latency)
and its status (``completed`` or ``degraded``). Prints one markdown row per run and a summary
per installation (median and worst). The machine's load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HEADER = (
    "| run | tree | status | late share | miss share | ctrl skipped | lag p50 ms | lag p99 ms | lag max ms "
    "| zenoh p99 ms | load |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def one_run(python: str, duration: float, out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cmd = [python, "-m", "fomuav_link", "run", "example2", "--clock", "realtime", "--duration", str(duration)]
    cmd += ["--no-plots", "--no-csv", "--quiet", "--out", str(out)]
    subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60 + 3 * duration)
    m = json.loads((out / "metrics.json").read_text())
    return {"status": m["status"], **m["realtime"]}


def row(i: int, label: str, r: dict) -> str:
    lag, lat = r.get("step_lag_s") or {}, r.get("latency_s") or {}

    def ms(d: dict, q: str) -> str:
        return f"{1e3 * d[q]:.2f}" if q in d else "n/a"

    return (
        f"| {i} | {label} | {r['status']} | {100 * r['late_share']:.1f} % | {100 * r['miss_share']:.2f} % "
        f"| {r['controller_skipped_steps']} | {ms(lag, 'p50')} | {ms(lag, 'p99')} | {ms(lag, 'max')} "
        f"| {ms(lat, 'p99')} | {os.getloadavg()[0]:.1f} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--python", help="a second installation's interpreter, run alternately (A/B)")
    ap.add_argument("--label", default="other", help="its name in the table")
    args = ap.parse_args()
    trees = [("this", sys.executable)] + ([(args.label, args.python)] if args.python else [])
    print(f"load average before: {os.getloadavg()[0]:.2f}; {args.runs} runs of {args.duration:g} s each\n")
    print(HEADER)
    results: dict[str, list[dict]] = {label: [] for label, _ in trees}
    with tempfile.TemporaryDirectory(prefix="bench-realtime-") as tmp:
        for i in range(args.runs):
            for label, python in trees:
                r = one_run(python, args.duration, Path(tmp) / f"{label}-{i}")
                results[label].append(r)
                print(row(i, label, r), flush=True)
    print("\n| tree | runs completed | late share median / worst | miss share median / worst |\n|---|---|---|---|")
    for label, rs in results.items():
        late = [r["late_share"] for r in rs]
        miss = [r["miss_share"] for r in rs]
        done = sum(r["status"] == "completed" for r in rs)
        print(
            f"| {label} | {done} of {len(rs)} | {100 * statistics.median(late):.1f} % / {100 * max(late):.1f} % "
            f"| {100 * statistics.median(miss):.2f} % / {100 * max(miss):.2f} % |"
        )
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
