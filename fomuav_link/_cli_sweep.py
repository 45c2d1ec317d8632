"""``fomuav sweep``: run the in-process simulator over a grid of scenario settings.

    fomuav sweep [SCENARIO] --vary PATH=VALUES [--vary PATH=VALUES ...] [--jobs N]
                 [--metric NAME] [--out DIR] [--set PATH=VALUE ...] [--duration S] [--dt S]
                 [--switching sign|boundary] [--memory soe|full] [--no-plots] [--no-csv] [--quiet]

``VALUES``: a comma list (``controller.k1=1,2,4``) or ``START:STOP:COUNT``
(``network.delay=0.02:0.2:10``). The grid is the product of the ``--vary`` axes (the first
slowest), run in ``--jobs`` worker processes (default: the number of cores). Writes
``<out>/point-NNNN_<settings>/`` (the run directory of ``fomuav sim`` for each point),
``summary.csv``, ``summary.md``, ``sweep.json`` and ``sweep_<metric>.png``. Exit codes: 0 every
point completed, 1 some point diverged or failed (all are in the summary), 2 bad input.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from ._cli_sim import add_scenario_arguments, default_out, resolve_scenario

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        required=True,
        metavar="PATH=VALUES",
        help="a swept field: comma list (controller.k1=1,2,4) or START:STOP:COUNT (network.delay=0.02:0.2:10)",
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: cores)")
    parser.add_argument("--metric", default="rms_error", help="the metric plotted over the grid (default rms_error)")


def main(args: argparse.Namespace) -> int:
    from .sweep import parse_axis, run_sweep

    base = resolve_scenario(args)
    axes = [parse_axis(v) for v in args.vary]
    out = args.out or default_out("sweep", base)
    n_points = 1
    for a in axes:
        n_points *= len(a.values)
    print(f"sweep {base.name}: {n_points} points over {', '.join(a.path for a in axes)} on {args.jobs} job(s) -> {out}")
    t0 = time.perf_counter()

    def progress(done, total, point, outcome):
        if args.quiet:
            return
        m = (outcome.metrics or {}).get(args.metric)
        value = f"{args.metric} {m:.4g}" if isinstance(m, float) else outcome.message[:80]
        print(
            f"[{done:>{len(str(total))}}/{total}] {time.perf_counter() - t0:7.1f} s  point {point.index} "
            f"{point.label}: {outcome.status}, {value}",
            file=sys.stderr,
            flush=True,
        )

    res = run_sweep(
        base, axes, out, jobs=args.jobs, metric=args.metric, plots=not args.no_plots, csv_out=not args.no_csv,
        progress=progress,
    )  # fmt: skip
    print(f"  {len(res.points)} points in {res.wall_s:.1f} s wall; {len(res.failed)} did not complete")
    for o in res.failed:
        print(f"  point {o.index} ({res.points[o.index].label}): {o.status}: {o.message}")
    print(f"  summary: {out / 'summary.md'}")
    return 0 if not res.failed else 1
