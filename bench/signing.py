"""What the default signing costs: per frame (pack and receive one LOCAL_POSITION_NED, signed and
unsigned, same process), and `fomuav run` end to end: Example 2 (12 UAVs, lockstep), signed with
the per-run key vs --insecure, alternated (A B A B); the stepping real-time factor and the ratio
of step times signed / insecure (>1 means signing is slower).

    python bench/signing.py [--duration 10] [--rounds 2] [--micro-only]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _ports import free_port_block
from fomuav_link.launch.run_cli import run_distributed
from fomuav_link.launch.swarm import with_fields

from fomuav_link.scenario import apply_overrides, load_scenario


def _run(insecure: bool, duration: float, out: Path) -> float:
    sc = apply_overrides(load_scenario("example2"), duration=duration, switching="boundary")
    sc = with_fields(
        sc,
        sitl={"base_port": free_port_block(10), "insecure": insecure},
        zenoh={"base_port": free_port_block(13)},
        run={"start_timeout": 120.0},
    )
    run = run_distributed(sc, out, plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    return run.info["statistics"]["totals"]["real_time_factor"]


def _micro(n: int = 20000) -> None:
    from fomuav_link.transport.mavlink_endpoint import MavlinkEndpoint

    values = (20, 1.5, -2.5, -3.5, 0.1, 0.2, 0.0)
    rows = []
    for key in (None, bytes(32)):
        tx, rx = MavlinkEndpoint(1, signing_key=key), MavlinkEndpoint(2, signing_key=key)
        pack = timeit.timeit(lambda tx=tx: tx.pack_hot(32, values), number=n) / n
        frames = iter([tx.pack_hot(32, values) for _ in range(n)])
        recv = timeit.timeit(lambda rx=rx, f=frames: rx.feed(next(f), ("127.0.0.1", 9)), number=n) / n
        rows.append((key is not None, pack, recv))
    print("| LOCAL_POSITION_NED | pack (us) | receive: check, decode (us) |")
    print("|---|---|---|")
    for signed, pack, recv in rows:
        print(f"| {'signed' if signed else 'unsigned'} | {1e6 * pack:.2f} | {1e6 * recv:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--micro-only", action="store_true")
    args = ap.parse_args()
    _micro()
    if args.micro_only:
        return
    rtf: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for insecure in (False, True):
                rtf[insecure].append(_run(insecure, args.duration, Path(tmp) / f"{r}-{insecure}"))
    signed, plain = sum(rtf[False]) / args.rounds, sum(rtf[True]) / args.rounds
    print(f"load: {os.getloadavg()[0]:.1f} (1 min)")
    print("| run (Example 2, lockstep) | real-time factor per round | mean |")
    print("|---|---|---|")
    print(f"| signed (default) | {', '.join(f'{x:.2f}' for x in rtf[False])} | {signed:.2f} |")
    print(f"| --insecure | {', '.join(f'{x:.2f}' for x in rtf[True])} | {plain:.2f} |")
    print(f"| step time signed / insecure | | {plain / signed:.3f} |")


if __name__ == "__main__":
    main()
