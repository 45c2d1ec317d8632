"""``fomuav compare``: run ftag, baseline and published on one scenario and tabulate.

    fomuav compare [SCENARIO] [--duration S] [--dt S] [--out DIR] [--switching ...] [--memory ...]

Writes ``DIR/<controller>/`` run directories and ``DIR/compare.md`` (the
article's Tables 1 and 2 layout, its numbers beside ours, the metric
definitions) plus ``compare.json``. Never tuned to match the article.
Exit code 0 when ftag and baseline completed (published may diverge: that
is a finding, reported), 1 otherwise.
"""

from __future__ import annotations

import argparse

from ._cli_sim import add_scenario_arguments, default_out, resolve_scenario
from .progress import Progress
from .results import RunStatus

__all__ = ["add_arguments", "main", "COMPARED"]

COMPARED = ("ftag", "baseline", "published")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from .report import write_compare_report, write_run_directory
    from .sim import simulate

    base = resolve_scenario(args)
    out = args.out or default_out("compare", base)
    metrics, statuses, notes = {}, {}, []
    for kind in COMPARED:
        scenario = resolve_scenario(args, controller=kind)
        progress = Progress(f"{scenario.name}/{kind}", scenario.clock.dt, quiet=args.quiet)
        progress.stepping(scenario.clock.steps)
        result = simulate(scenario, progress=progress)
        progress.close()
        m, _ = write_run_directory(
            result, out / kind, plots=not args.no_plots, csv=not args.no_csv, phase=progress.phase
        )
        metrics[kind], statuses[kind] = m, result.status
        line = (
            f"`{kind}`: {result.status.value} at t = {result.t[-1]:.2f} s"
            + (f" ({result.message})" if result.message else "")
            + f"; steady hull distance {m.hull_distance_steady:.4g} m, final m_hat mean "
            + (f"{float(result.m_hat[-1].mean()):.4g} kg" if result.steps else "n/a")
            + f"; wall {result.info['wall_time_s']:.1f} s"
        )
        notes.append(line)
        print(line)
    notes.append(
        "`published` measures e with the printed minus on the leader term: its own containment error is not "
        "zero inside the hull, so compare it on the distance to the hull."
    )
    path = write_compare_report(base.name, metrics, out, notes)
    print(f"comparison: {path}")
    ok = statuses["ftag"] is RunStatus.COMPLETED and statuses["baseline"] is RunStatus.COMPLETED
    return 0 if ok else 1
