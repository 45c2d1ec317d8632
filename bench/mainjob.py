"""The main job, several runs: `fomuav run example2` in lockstep (speed) or real time (quality).

    python bench/mainjob.py                          # 5 realtime runs of 10 s, this installation
    python bench/mainjob.py --runs 2 --duration 60   # issue 11's 60 s realtime case
    python bench/mainjob.py --clock lockstep --duration 20   # stepping speed and start-up
    python bench/mainjob.py --python /tmp/oldvenv/bin/python --label before
        # A/B: runs alternate between this interpreter and another installation (e.g. an older
        # commit installed in its own venv), so that both see the same minutes of the machine

Each run is the command a user types (a subprocess ``python -m fomuav_link run ...``, with
PYTHONDONTWRITEBYTECODE unset so that every process imports from cached bytecode, as an
installed package does). The figures come from the run's own files: status, start-up
(processes.json), real-time factor (statistics.json, lockstep) and metrics.json ``realtime``
(the vehicles' late-step and deadline-miss shares, the controllers' skipped steps, the step-lag
percentiles, zenoh latency). Prints one markdown row per run and a summary per installation
(median and worst). The load average printed in each row includes the run's own processes.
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

HEADER = {
    "realtime": "| run | tree | status | start-up s | late share | miss share | ctrl skipped | lag p50 ms "
    "| lag p99 ms | lag max ms | follower jitter p99 ms | zenoh p99 ms | load |"
    "\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    "lockstep": "| run | tree | status | start-up s | real-time factor | load |\n|---|---|---|---:|---:|---:|",
}


def one_run(python: str, clock: str, duration: float, out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cmd = [python, "-m", "fomuav_link", "run", "example2", "--clock", clock, "--duration", str(duration)]
    cmd += ["--no-plots", "--no-csv", "--quiet", "--out", str(out)]
    subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60 + 3 * duration)
    m = json.loads((out / "metrics.json").read_text())
    procs = json.loads((out / "processes.json").read_text())
    totals = json.loads((out / "statistics.json").read_text()).get("totals", {})
    return {
        "status": m["status"],
        "start_s": procs["start_s"],
        "rtf": totals.get("real_time_factor"),
        "jitter_s": totals.get("step_jitter_s") or {},
        **(m.get("realtime") or {}),
    }


def row(i: int, label: str, clock: str, r: dict) -> str:
    head = f"| {i} | {label} | {r['status']} | {r['start_s']:.1f} |"
    if clock == "lockstep":
        return f"{head} {r['rtf']:.2f}x | {os.getloadavg()[0]:.1f} |"
    lag, lat = r.get("step_lag_s") or {}, r.get("latency_s") or {}

    def ms(d: dict, q: str) -> str:
        return f"{1e3 * d[q]:.2f}" if q in d else "n/a"

    return (
        f"{head} {100 * r['late_share']:.1f} % | {100 * r['miss_share']:.2f} % "
        f"| {r['controller_skipped_steps']} | {ms(lag, 'p50')} | {ms(lag, 'p99')} | {ms(lag, 'max')} "
        f"| {ms(r['jitter_s'], 'p99')} | {ms(lat, 'p99')} | {os.getloadavg()[0]:.1f} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--python", help="a second installation's interpreter, run alternately (A/B)")
    ap.add_argument("--label", default="other", help="its name in the table")
    args = ap.parse_args()
    trees = [("this", sys.executable)] + ([(args.label, args.python)] if args.python else [])
    print(f"load average before: {os.getloadavg()[0]:.2f}; {args.runs} runs of {args.duration:g} s each\n")
    print(HEADER[args.clock])
    results: dict[str, list[dict]] = {label: [] for label, _ in trees}
    with tempfile.TemporaryDirectory(prefix="bench-realtime-") as tmp:
        for i in range(args.runs):
            for label, python in trees:
                r = one_run(python, args.clock, args.duration, Path(tmp) / f"{label}-{i}")
                results[label].append(r)
                print(row(i, label, args.clock, r), flush=True)
    print(
        "\n| tree | runs completed | start-up median / worst s | "
        + (
            "real-time factor median / worst |"
            if args.clock == "lockstep"
            else "late share median / worst | miss share median / worst |"
        )
        + "\n|---|---|---|---|"
        + ("" if args.clock == "lockstep" else "---|")
    )
    for label, rs in results.items():
        done = sum(r["status"] == "completed" for r in rs)
        start = [r["start_s"] for r in rs]
        cells = [f"{done} of {len(rs)}", f"{statistics.median(start):.1f} / {max(start):.1f}"]
        if args.clock == "lockstep":
            rtf = [r["rtf"] for r in rs]
            cells.append(f"{statistics.median(rtf):.2f}x / {min(rtf):.2f}x")
        else:
            late, miss = [r["late_share"] for r in rs], [r["miss_share"] for r in rs]
            cells.append(f"{100 * statistics.median(late):.1f} % / {100 * max(late):.1f} %")
            cells.append(f"{100 * statistics.median(miss):.2f} % / {100 * max(miss):.2f} %")
        print(f"| {label} | " + " | ".join(cells) + " |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
