"""Lockstep throughput of the SITL vehicles over MAVLink (setpoint -> step -> telemetry).

One driver process plays every controller: for each step it waits for each vehicle's
LOCAL_POSITION_NED of step k and answers with a force setpoint stamped k (the fast codec through
``MavlinkEndpoint``, as the controller processes do). Vehicles run as real processes on loopback:

- ``1``      one vehicle in one emulator process
- ``12x1``   12 vehicles in one emulator process (one vectorised plant)
- ``1x12``   12 vehicles in 12 emulator processes

Plants: ``python`` (the scenario's FractionalPlant, example 2: 10 plant substeps of 1 ms per 10 ms
control step), ``python-sub1`` (the same with 1 substep) and ``null`` (no physics: state held,
isolates the MAVLink and loop cost). Usage::

    python bench/mavlink.py [--steps 300] [--cases 1,12x1,1x12] [--plants null,python-sub1,python]

Prints a markdown table: steps per second and wall ms per step (mean over the run, after 20
warm-up steps), the median and p95 step, and the real-time factor at dt = 10 ms. With a real
plant the driver's constant force does not hold the vehicles up, and once no vehicle holds the
lockstep barrier (armed in OFFBOARD, not in failsafe) the emulator steps at the wall clock's
10 ms: the mean and p95 of those rows include such steps; read the median.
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fomuav_link.scenario import load_scenario, parse_scenario, scenario_to_dict  # noqa: E402
from fomuav_link.transport import mavlink_codec as codec  # noqa: E402
from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint  # noqa: E402

WARMUP = 20


class NullPlant:
    """Holds the initial state: the plant contract with no physics (for isolating MAVLink)."""

    def __init__(self, scenario, ids):
        self.x0 = np.array([scenario.follower(i).x0 for i in ids], dtype=float)
        self.n = len(ids)

    def _out(self, k):
        from fomuav_link.model.plant import PlantOutput

        z = np.zeros((self.n, 3))
        return PlantOutput(k, k * 0.01, self.x0.copy(), z, np.full(self.n, 1.8), z, np.zeros((self.n, 3), bool))

    def reset(self):
        return self._out(0)

    def step(self, u_c, k):
        return self._out(k + 1)


def _scenario(plant: str):
    """Example 2 with 12 followers (two more on its line, leaders renumbered 12, 13)."""
    d = scenario_to_dict(load_scenario("example2"))
    remap = {10: 12, 11: 13}
    for ld in d["leaders"]:
        ld["id"] = remap[ld["id"]]
    for link in d["network"]["links"]:
        link["sender"] = remap.get(link["sender"], link["sender"])
    template = d["followers"][-1]
    for i in (10, 11):
        d["followers"].append({**template, "id": i, "x0": [-6 + 0.5 * (i + 1), 3 - 0.3 * (i + 1), 1.0]})
    d["network"]["links"] += [{"sender": 9, "receiver": 10}, {"sender": 10, "receiver": 11}]
    if plant == "python-sub1":
        d["clock"]["plant_substeps"] = 1
    # 12 processes are armed one after the other: a long timeout keeps the first ones from entering
    # the failsafe (and free-running) before the driver has armed the last one.
    for v in (d["vehicle"], *[f.get("vehicle") or {} for f in d["followers"]]):
        v["setpoint_timeout"] = 60.0
    return parse_scenario(d)


def serve(args) -> int:
    """Run one emulator process (called by the benchmark itself)."""
    from fomuav_link.sitl.emulator import Emulator, EmulatorConfig
    from fomuav_link.sitl.plants import make_plant

    sc = _scenario(args.plant)
    lo, hi = (int(p) for p in args.ids.split("-"))
    ids = tuple(range(lo, hi + 1))
    plant = NullPlant(sc, ids) if args.plant == "null" else make_plant("python", sc, ids)
    cfg = EmulatorConfig(
        scenario=sc, vehicle_ids=ids, log_dir=Path(args.log_dir), base_port=args.port, steps=args.steps
    )
    emu = Emulator(cfg, plant)
    if args.profile:
        import cProfile

        cProfile.runctx("emu.run()", globals(), {"emu": emu}, args.profile)
    else:
        emu.run()
    return 0


def _free_base(n: int) -> int:
    sys.path.insert(0, str(ROOT / "tests"))
    from _ports import free_port_block

    return free_port_block(n)


def run_case(case: str, plant: str, steps: int, profile: str = "") -> dict:
    n = 1 if case == "1" else 12
    groups = [(0, 0)] if case == "1" else ([(0, 11)] if case == "12x1" else [(i, i) for i in range(12)])
    base = _free_base(n)
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        for lo, hi in groups:
            cmd = [
                sys.executable,
                __file__,
                "serve",
                "--ids",
                f"{lo}-{hi}",
                "--port",
                str(base),
                "--steps",
                str(steps),
                "--plant",
                plant,
                "--log-dir",
                tmp,
                *(["--profile", profile] if profile else []),
            ]
            procs.append(subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.DEVNULL))
        eps = [MavlinkEndpoint(255, 190, remotes=[("127.0.0.1", base + i)]).open() for i in range(n)]
        try:
            times = _drive(eps, steps)
        finally:
            for ep in eps:
                ep.close()
            for p in procs:
                p.send_signal(2)
            for p in procs:
                p.wait(timeout=30)
        summary = json.loads((Path(tmp) / "vehicle_0_summary.json").read_text())
    per_step = np.diff(times[WARMUP:])
    return {
        "case": case,
        "plant": plant,
        "steps": steps,
        "steps_per_s": 1.0 / float(per_step.mean()),
        "ms_per_step": 1e3 * float(per_step.mean()),
        "median_ms": 1e3 * float(np.median(per_step)),
        "p95_ms": 1e3 * float(np.percentile(per_step, 95)),
        "rejected": summary["rejected_total"],
    }


def _drive(eps: list[MavlinkEndpoint], steps: int) -> np.ndarray:
    """Connect, arm, then lockstep ``steps`` steps; wall time at which each step's telemetry was complete."""
    import select

    n = len(eps)
    socks = [ep._require() for ep in eps]
    armed = [False] * n
    deadline = time.monotonic() + 30
    while not all(armed):
        if time.monotonic() > deadline:
            raise RuntimeError("vehicles did not arm")
        for i, ep in enumerate(eps):
            if not armed[i]:
                ep.send(ep.mav.heartbeat_encode(6, 8, 0, 0, 0))
                ep.send(ep.mav.command_long_encode(i + 1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        select.select(socks, [], [], 0.1)
        for i, ep in enumerate(eps):
            for r in ep.receive():
                if r.name == "COMMAND_ACK" and r.msg.command == 400 and r.msg.result == 0:
                    armed[i] = True
    times = np.zeros(steps + 1)
    fz = -1.8 * 9.81  # NED force that about holds the payload-laden vehicle
    for k in range(steps + 1):
        want = round(k * 10)
        pending = set(range(n))
        while pending:
            ready, _, _ = select.select([socks[i] for i in pending], [], [], 5.0)
            if not ready:
                raise RuntimeError(f"step {k}: no telemetry from {sorted(pending)}")
            for i in list(pending):
                if socks[i] in ready:
                    for r in eps[i].receive():
                        if r.msg_id == codec.MSG_LOCAL_POSITION_NED and r.msg.time_boot_ms == want:
                            pending.discard(i)
                            if k < steps:
                                eps[i].send_hot(
                                    codec.MSG_SET_POSITION_TARGET_LOCAL_NED,
                                    (want, i + 1, 1, 1, 3647, 0, 0, 0, 0, 0, 0, 0.0, 0.0, fz, 0, 0),
                                )
        times[k] = time.perf_counter()
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd")
    s = sub.add_parser("serve")
    s.add_argument("--ids", required=True)
    s.add_argument("--port", type=int, required=True)
    s.add_argument("--steps", type=int, required=True)
    s.add_argument("--plant", default="python")
    s.add_argument("--log-dir", required=True)
    s.add_argument("--profile", default="", help="write a cProfile of the emulator here")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--cases", default="1,12x1,1x12")
    ap.add_argument("--plants", default="null,python-sub1,python")
    args = ap.parse_args(argv)
    if args.cmd == "serve":
        return serve(args)
    rows = []
    print("| case | plant | steps/s | ms/step | median ms | p95 ms | x real time (dt 10 ms) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for plant in args.plants.split(","):
        for case in args.cases.split(","):
            r = run_case(case, plant, args.steps)
            rows.append(r)
            print(
                f"| {case} | {plant} | {r['steps_per_s']:.0f} | {r['ms_per_step']:.2f} | {r['median_ms']:.2f} "
                f"| {r['p95_ms']:.2f} | "
                f"{r['steps_per_s'] * 0.01:.1f} |",
                flush=True,
            )
    print(f"\n{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
