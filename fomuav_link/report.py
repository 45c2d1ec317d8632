"""Run directories and Markdown reports.

A run directory (SPEC section 5) holds::

    scenario.toml      the scenario as resolved (file, then flags)
    metrics.json       compute_metrics(result)
    timeseries.npz     every series, float64 (RunResult.save)
    timeseries.csv     long format, one row per step and vehicle
    *.png              plots.PLOT_FILES
    report.md          the metric table with the definitions, and the plots

``write_compare_report`` tabulates several controllers on one scenario in
the layout of the article's Tables 1 and 2, the article's numbers beside
ours (they are anchors, never targets).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from .metrics import Metrics, compute_metrics, definitions_markdown, markdown_cell, metric_definitions
from .plots import write_plots
from .results import RunResult
from .scenario import dump_scenario_toml

__all__ = ["write_run_directory", "run_report_markdown", "write_compare_report", "compare_markdown", "ARTICLE_TABLES"]

# SPEC section 4: the article's numbers (Table 1 baseline is its ref. [7], not our baseline).
ARTICLE_TABLES = {
    "table1": {
        "baseline": {"rms_error": 0.192, "convergence_time": 8.54, "u_max": 4.92, "payload_error": 0.53},
        "proposed": {"rms_error": 0.061, "convergence_time": 4.83, "u_max": 4.76, "payload_error": 0.07},
    },
    "table2": {
        "baseline": {"max_error": 0.48, "steady_error": "> 0.1", "convergence_time": 22.5},
        "proposed": {"max_error": 0.12, "steady_error": "~ 0", "convergence_time": 11.8},
    },
}


def _fmt(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.3e}"
    return str(v)


def run_report_markdown(result: RunResult, metrics: Metrics, plots: list[str] | None = None) -> str:
    """report.md of one run: what ran, how it ended, the metric table with definitions, the plots."""
    sc = result.scenario
    c = sc.controller
    info = result.info
    lines = [
        f"# Run report: {sc.name}, controller `{c.kind}`",
        "",
        sc.description,
        "",
        f"- status: **{result.status.value}**" + (f" ({result.message})" if result.message else ""),
        f"- simulated {result.t[-1]:.3f} s of {sc.clock.duration} s, dt = {sc.clock.dt} s, "
        f"plant substeps {sc.clock.plant_substeps}, memory `{sc.numerics.memory}`",
        f"- followers {len(sc.followers)}, leaders {len(sc.leaders)}, delay {sc.network.delay} s, "
        f"switching `{c.switching}`" + (f" (phi = {c.phi})" if c.switching == "boundary" else ""),
        f"- gains: l1 {c.lambda1}, l2 {c.lambda2}, rho {c.rho}, k1 {c.k1}, k2 {c.k2}, "
        f"gamma_m {c.gamma_m}, gamma_w {c.gamma_w}, m_hat(0) {c.m_hat0} kg, NN {c.nn.centres} centres",
    ]
    for key in ("plant", "wire", "wall_time_s", "real_time_factor"):
        if key in info:
            lines.append(f"- {key.replace('_', ' ')}: {_fmt(info[key]) if isinstance(info[key], float) else info[key]}")
    lines += ["", "## Metrics", "", "| metric | value | unit | definition |", "|---|---|---|---|"]
    values = metrics.to_dict()
    for name, unit, definition in metric_definitions():
        lines.append(f"| `{name}` | {_fmt(values[name])} | {unit} | {markdown_cell(definition)} |")
    lines += [
        "",
        "Threshold eps = 0.1 m; steady window t >= T/2. Variants: `ftag` = corrected law (SPEC section 3), "
        "`published` = the article's equations as printed, `baseline` = ftag without mass adaptation and NN.",
    ]
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{Path(p).stem}]({Path(p).name})" for p in plots]
    return "\n".join(lines) + "\n"


def write_run_directory(
    result: RunResult,
    directory: str | Path,
    *,
    plots: bool = True,
    csv: bool = True,
    phase: Callable[[str], None] | None = None,
) -> tuple[Metrics, list[Path]]:
    """Write the whole run directory; returns the metrics and the files written. ``phase(text)``
    is told what is being written (``Progress.phase``)."""
    say = phase or (lambda _text: None)
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    written = []
    p = d / "scenario.toml"
    p.write_text(dump_scenario_toml(result.scenario))
    written.append(p)
    p = d / "metrics.json"
    p.write_text(metrics.to_json() + "\n")
    written.append(p)
    say("writing time series (timeseries.npz" + (", .csv)" if csv else ")"))
    written += result.save(d, csv=csv)
    if plots:
        say("writing plots")
    pngs = write_plots(result, d, metrics) if plots else []
    written += pngs
    say("writing report.md")
    p = d / "report.md"
    p.write_text(run_report_markdown(result, metrics, [str(x) for x in pngs]))
    written.append(p)
    return metrics, written


# --------------------------------------------------------------------------- comparison


def compare_markdown(scenario_name: str, metrics: dict[str, Metrics], notes: list[str] | None = None) -> str:
    """The comparison report: Tables 1 and 2 in the article's layout, ours beside the article's."""
    a1, a2 = ARTICLE_TABLES["table1"], ARTICLE_TABLES["table2"]
    m = {k: v.to_dict() for k, v in metrics.items()}
    lines = [
        f"# Controller comparison on `{scenario_name}`",
        "",
        "Our numbers come from this run; the article's numbers (SPEC section 4) are printed beside",
        "them as anchors. The article does not say which example its tables use nor how it computes",
        "each metric; ours are defined below, once, in `fomuav_link/metrics.py`. Nothing is tuned to",
        "match. The article's Table 1 baseline is its reference [7] (a different controller), its",
        "Table 2 baseline is the proposed law without payload adaptation, which is our `baseline`.",
        "",
        "## Table 1 (layout of the article's Table 1)",
        "",
        "| method | RMS containment error (m) | conv. time (s) | max horizontal input (N) | payload error vs m (kg) | payload error vs m/g_i3 (kg) | status |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, key in (("article: ref. [7]", "baseline"), ("article: proposed", "proposed")):
        r = a1[key]
        lines.append(
            f"| {label} | {r['rms_error']} | {r['convergence_time']} | {r['u_max']} | {r['payload_error']} | - | - |"
        )
    for kind, v in m.items():
        lines.append(
            f"| ours: `{kind}` | {_fmt(v['rms_error'])} | {_fmt(v['convergence_time'])} | "
            f"{_fmt(v['max_u_horizontal_applied'])} | {_fmt(v['payload_error_m'])} | "
            f"{_fmt(v['payload_error_m_over_g3'])} | {v['status']} |"
        )
    lines += [
        "",
        "Columns: `rms_error`, `convergence_time`, `max_u_horizontal_applied` (the article's |u|_max,",
        "bound +-5 N; our vertical bound is separate, SPEC 3.4), `payload_error_m` and",
        "`payload_error_m_over_g3` (at hover the estimate can only reach m/g_i3, SPEC 3.5).",
        "",
        "## Table 2 (layout of the article's Table 2)",
        "",
        "| performance metric | article: without adaptive payload estimation | article: proposed | "
        + " | ".join(f"ours: `{k}`" for k in m)
        + " |",
        "|---|---|---|" + "---|" * len(m),
    ]
    rows = [
        ("Maximum containment error (m)", "max_error", "max_error_after_convergence"),
        ("Steady-state containment error (m)", "steady_error", "max_error_steady"),
        ("Convergence time (s)", "convergence_time", "convergence_time"),
        ("Sliding surface residual (m)", None, "sliding_residual_steady"),
        ("Control input chattering (N/s)", None, "chattering_commanded"),
        ("Payload error vs m, steady (kg)", None, "payload_error_m_steady"),
        ("Distance to hull, steady max (m)", None, "hull_distance_steady"),
    ]
    art_text = {
        "Sliding surface residual (m)": ("persistent oscillations", "converges to zero"),
        "Control input chattering (N/s)": ("severe", "mild"),
        "Payload error vs m, steady (kg)": ("-", "-"),
        "Distance to hull, steady max (m)": ("-", "-"),
    }
    for label, akey, ours in rows:
        if akey is not None:
            ab, ap = a2["baseline"][akey], a2["proposed"][akey]
        else:
            ab, ap = art_text[label]
        lines.append(f"| {label} | {ab} | {ap} | " + " | ".join(_fmt(v[ours]) for v in m.values()) + " |")
    lines += [
        "",
        "Rows: `max_error_after_convergence`, `max_error_steady`, `convergence_time`,",
        "`sliding_residual_steady`, `chattering_commanded`, `payload_error_m_steady`, `hull_distance_steady`.",
    ]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    lines += [
        "",
        "## All metrics",
        "",
        "| metric | " + " | ".join(f"`{k}`" for k in m) + " |",
        "|---|" + "---|" * len(m),
    ]
    for name, _unit, _d in metric_definitions():
        lines.append(f"| `{name}` | " + " | ".join(_fmt(v[name]) for v in m.values()) + " |")
    lines += ["", "## Metric definitions", "", definitions_markdown()]
    return "\n".join(lines) + "\n"


def write_compare_report(
    scenario_name: str, metrics: dict[str, Metrics], directory: str | Path, notes: list[str] | None = None
) -> Path:
    """Write ``compare.md`` and ``compare.json`` into ``directory``; returns the Markdown path."""
    import json

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / "compare.json").write_text(json.dumps({k: v.to_dict() for k, v in metrics.items()}, indent=2) + "\n")
    p = d / "compare.md"
    p.write_text(compare_markdown(scenario_name, metrics, notes))
    return p
