"""Run directories and Markdown reports.

A run directory (SPEC section 5) holds the files of :data:`RUN_FILES` (``fomuav sim`` writes the
first group, ``fomuav run`` all of them); ``docs/run-directory.md`` is generated from that list
and every ``report.md`` links the files its run wrote.

``write_compare_report`` tabulates several controllers on one scenario in
the layout of the article's Tables 1 and 2, the article's numbers beside
ours (they are anchors, never targets).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path

from .metrics import (
    Metrics,
    compute_metrics,
    definitions_markdown,
    markdown_cell,
    metric_definitions,
    metric_value_text,
    missing_reasons,
)
from .results import RunResult
from .scenario import dump_scenario_toml

__all__ = [
    "contract_markdown",
    "write_run_directory",
    "run_report_markdown",
    "write_compare_report",
    "compare_markdown",
    "ARTICLE_TABLES",
    "RUN_FILES",
    "run_directory_markdown",
    "undocumented_files",
    "summary_lines",
]

# Every file a run directory can hold: (path pattern, ``<i>``/``<k>``/``<name>`` for ids and names,
# who writes it, what it is). One list: report.md's links and docs/run-directory.md come from it.
RUN_FILES: tuple[tuple[str, str, str], ...] = (
    ("scenario.toml", "sim, run", "the scenario as resolved (file, then flags); `fomuav sim scenario.toml` reruns it"),
    ("metrics.json", "sim, run", "every metric of docs/metrics.md (missing values as null)"),
    ("report.md", "sim, run", "this summary: how the run ended, the metrics with their reasons when n/a, the files"),
    ("timeseries.npz", "sim, run", "every series of the run, float64 (`fomuav_link.results.RunResult.load`)"),
    ("timeseries.csv", "sim, run", "the same in long format, one row per step and follower (not with --no-csv)"),
    ("trajectories.png", "sim, run", "x-y paths, the leaders' hull at a few instants, positions at those instants"),
    ("errors.png", "sim, run", "containment error norms (log scale), eps and the convergence time"),
    ("containment.png", "sim, run", "distance to the leaders' hull (log scale), eps, followers within eps"),
    ("mass.png", "sim, run", "true mass, m/g_i3 and the estimates m_hat"),
    ("inputs.png", "sim, run", "applied and commanded forces per axis with the bounds (commanded never clipped)"),
    ("sliding.png", "sim, run", "sliding variables per axis"),
    ("topology.png", "sim, run", "the communication graph"),
    (
        "plant_contract.md",
        "sim, run",
        "with a swapped plant FMU (`--plant fmu:PATH`): what it lacks and what the run does instead (docs/fmu-swap.md)",
    ),
    ("processes.json", "run", "every process: pid, exit status, lost or not, how detected, its last log lines if lost"),
    (
        "statistics.json",
        "run",
        "per follower and vehicle, and in total: waits, compute time, deadline misses, late neighbour samples, failsafe steps, step jitter, real-time factor",
    ),
    ("vehicles/vehicle_<i>.tlog", "run", "every MAVLink message in and out of vehicle i (mavlogdump.py, MAVExplorer)"),
    ("vehicles/vehicle_<i>.npz", "run", "vehicle i's float64 states, commands received, applied force, failsafe flags"),
    (
        "vehicles/vehicle_<i>_summary.json",
        "run",
        "vehicle i's counters: steps, frames in/out, setpoints accepted, failsafe, refused messages by reason, tlog records",
    ),
    (
        "vehicles/.vehicle_<i>_signing.json",
        "run",
        "the last signing timestamp of each MAVLink stream of vehicle i (a restarted vehicle refuses replays)",
    ),
    ("signals/controller_<i>.npz", "run", "controller i's signals at every step (s, e, ev, m_hat, NN, u_c)"),
    ("signals/leader_<k>.npz", "run", "leader k's published states (k, x, v_alpha)"),
    ("logs/<name>.log", "run", "each process's stdout and stderr (vehicles, vehicle_<i>, controller_<i>, leader_<k>)"),
)


def _glob(pattern: str) -> str:
    """A RUN_FILES pattern as a glob (``vehicles/vehicle_<i>.tlog`` -> ``vehicles/vehicle_*.tlog``)."""
    return re.sub(r"<\w+>", "*", pattern)


def undocumented_files(directory: str | Path) -> list[str]:
    """Files of the run directory that no RUN_FILES pattern describes (paths relative to it)."""
    d = Path(directory)
    documented = {p for pattern, _w, _d in RUN_FILES for p in d.glob(_glob(pattern))}
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file() and p not in documented)


def run_directory_markdown() -> str:
    """The run directory as a Markdown table (docs/run-directory.md's table), from RUN_FILES."""
    rows = ["| file | written by | what it is |", "|---|---|---|"]
    rows += [f"| `{p}` | `fomuav {w.replace(', ', '`, `fomuav ')}` | {markdown_cell(d)} |" for p, w, d in RUN_FILES]
    return "\n".join(rows)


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


def summary_lines(metrics: Metrics) -> list[str]:
    """The few numbers a CLI prints after a run (``fomuav sim`` and ``fomuav run`` alike), each
    missing value with its reason."""
    v, why = metrics.to_dict(), missing_reasons(metrics)

    def num(name: str, unit: str) -> str:
        if name not in why:
            return f"{_fmt(v[name], 4)} {unit}"
        return f"{'never' if unit == 's' else 'n/a'} ({why[name]})"

    return [
        f"rms error {num('rms_error', 'm')} (t >= T/2: {num('rms_error_steady', 'm')}), "
        f"convergence {num('convergence_time', 's')}",
        f"distance to the leaders' hull: steady max {num('hull_distance_steady', 'm')}, "
        f"hull convergence {num('hull_convergence_time', 's')}",
        f"max commanded |u_xy| {num('max_u_horizontal_commanded', 'N')}, horizontal saturation "
        + metric_value_text(metrics, "saturation_share_horizontal", lambda x: f"on {100 * (x or 0):.1f} % of steps")
        + ", sign changes/s of u_xy in steady state "
        + metric_value_text(metrics, "sign_changes_per_s_steady", lambda x: _fmt(x, 3)),
    ]


def _files_section(d: Path) -> list[str]:
    lines = []
    for pattern, _who, what in RUN_FILES:
        found = sorted(
            d.glob(_glob(pattern)), key=lambda p: [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", p.name)]
        )
        if pattern == "report.md":
            found = found or [d / "report.md"]
        if not found:
            continue
        links = ", ".join(f"[{p.relative_to(d).as_posix()}]({p.relative_to(d).as_posix()})" for p in found)
        lines.append(f"- {links}: {what}")
    return lines


def run_report_markdown(
    result: RunResult, metrics: Metrics, plots: list[str] | None = None, directory: str | Path | None = None
) -> str:
    """report.md of one run: what ran, how it ended, where its numbers come from, the metric table
    with definitions (each n/a with its reason), the files of ``directory`` and the plots."""
    sc = result.scenario
    c = sc.controller
    info = result.info
    distributed = "statistics" in info or "processes" in info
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
    if "realtime_summary" in info:  # launch/realtime.py: late steps, deadline misses, lag, latency
        lines.append(f"- {info['realtime_summary']}")
    for key in ("plant", "wire", "wall_time_s", "real_time_factor"):
        if key in info:
            lines.append(f"- {key.replace('_', ' ')}: {_fmt(info[key]) if isinstance(info[key], float) else info[key]}")
    lines += [
        "",
        "## Where these numbers come from",
        "",
        "Every number below is computed from this run's own time series (`timeseries.npz`) by "
        "`fomuav_link/metrics.py`, with the definitions in the table (and in `docs/metrics.md`).",
        (
            "This run is distributed (`fomuav run`): positions and applied forces come from the vehicles' "
            "float64 logs (`vehicles/*.npz`), the controllers' signals from `signals/*.npz`."
            if distributed
            else "This run is in-process (`fomuav sim`)."
        ),
        "The results table of the README comes from `fomuav compare` (the in-process simulator, each "
        "controller on the scenario as shipped, 60 s, sign switching): its numbers differ from this run's "
        "whenever the scenario, duration, switching, delay, plant or clock differ.",
        "",
        "## Metrics",
        "",
        "| metric | value | unit | definition |",
        "|---|---|---|---|",
    ]
    values = metrics.to_dict()
    why = missing_reasons(metrics)
    for name, unit, definition in metric_definitions():
        if name in metrics.not_measured:
            value = markdown_cell(why[name])  # "not measured: the plant gives no ..."
        else:
            value = f"n/a ({markdown_cell(why[name])})" if name in why else _fmt(values[name])
        lines.append(f"| `{name}` | {value} | {unit} | {markdown_cell(definition)} |")
    if result.absent:
        lines += ["", f"Absent from the plant's outputs (NaN in the time series): {', '.join(result.absent)}."]
    contract = info.get("plant_contract")
    if contract:
        lines += ["", "## Plant FMU contract", "", _contract_markdown(contract).rstrip()]
    lines += [
        "",
        "Threshold eps = 0.1 m; steady window t >= T/2. Variants: `ftag` = corrected law (SPEC section 3), "
        "`published` = the article's equations as printed, `baseline` = ftag without mass adaptation and NN.",
    ]
    if directory is not None:
        lines += ["", "## Files of this run", "", *_files_section(Path(directory))]
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{Path(p).stem}]({Path(p).name})" for p in plots]
    return "\n".join(lines) + "\n"


def contract_markdown(rows: list[dict], fmu: str = "") -> str:
    """The table of what a swapped plant FMU lacks (rows: dicts with ``item``, ``missing``,
    ``instead``; fmu/contract.py builds them) as Markdown."""
    head = f"Plant FMU `{fmu}`: " if fmu else ""
    if not rows:
        return f"{head}offers every port and parameter of the contract.\n"
    lines = [f"{head}what it lacks and what the run does instead.", "", "| item | missing | instead |", "|---|---|---|"]
    lines += [
        f"| {markdown_cell(r['item'])} | {markdown_cell(r['missing'])} | {markdown_cell(r['instead'])} |" for r in rows
    ]
    return "\n".join(lines) + "\n"


def _contract_markdown(contract: dict) -> str:
    return contract_markdown(contract.get("rows", []), contract.get("fmu", ""))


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
    data = metrics.to_dict()
    if "realtime" in result.info:  # a realtime distributed run's quality (launch/realtime.py)
        data["realtime"] = result.info["realtime"]
    p.write_text(json.dumps(data, indent=2) + "\n")
    written.append(p)
    say("writing time series (timeseries.npz" + (", .csv)" if csv else ")"))
    written += result.save(d, csv=csv)
    pngs = []
    if plots:
        say("writing plots")
        from .plots import write_plots  # matplotlib's import (~0.4 s) only for runs that plot

        pngs = write_plots(result, d, metrics)
    written += pngs
    contract = result.info.get("plant_contract")
    if contract:
        p = d / "plant_contract.md"
        p.write_text(_contract_markdown(contract))
        written.append(p)
    say("writing report.md")
    p = d / "report.md"
    p.write_text(run_report_markdown(result, metrics, [str(x) for x in pngs], d))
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
        "| method | RMS containment error (m) | conv. time (s) | max horizontal input (N) | horizontal saturation (share of steps) | payload error vs m (kg) | payload error vs m/g_i3 (kg) | status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, key in (("article: ref. [7]", "baseline"), ("article: proposed", "proposed")):
        r = a1[key]
        lines.append(
            f"| {label} | {r['rms_error']} | {r['convergence_time']} | {r['u_max']} | - | {r['payload_error']} | - | - |"
        )
    for kind, v in m.items():
        lines.append(
            f"| ours: `{kind}` | {_fmt(v['rms_error'])} | {_fmt(v['convergence_time'])} | "
            f"{_fmt(v['max_u_horizontal_commanded'])} | {_fmt(v['saturation_share_horizontal'])} | "
            f"{_fmt(v['payload_error_m'])} | "
            f"{_fmt(v['payload_error_m_over_g3'])} | {v['status']} |"
        )
    lines += [
        "",
        "Columns: `rms_error`, `convergence_time`, `max_u_horizontal_commanded` (ours is what the controller",
        "commands: the applied force always reaches the +-5 N bound in the transient, so its maximum tells",
        "nothing; the article's |u|_max is below its bound), `saturation_share_horizontal`,",
        "`payload_error_m` and `payload_error_m_over_g3` (at hover the estimate can only reach m/g_i3, SPEC 3.5).",
        "",
        "## Table 2 (layout of the article's Table 2)",
        "",
        "| performance metric | article: without adaptive payload estimation | article: proposed | "
        + " | ".join(f"ours: `{k}`" for k in m)
        + " |",
        "|---|---|---|" + "---|" * len(m),
    ]
    rows = [
        ("Maximum containment error after the first entry (m)", "max_error", "max_error_after_first_entry"),
        ("Steady-state containment error (m)", "steady_error", "max_error_steady"),
        ("Convergence time (s)", "convergence_time", "convergence_time"),
        ("Sliding surface residual (m)", None, "sliding_residual_steady"),
        ("Control input chattering (N/s)", None, "chattering_commanded"),
        ("Sign changes of u_xy applied, steady (1/s)", None, "sign_changes_per_s_steady"),
        ("Payload error vs m, steady (kg)", None, "payload_error_m_steady"),
        ("Distance to hull, steady max (m)", None, "hull_distance_steady"),
    ]
    art_text = {
        "Sliding surface residual (m)": ("persistent oscillations", "converges to zero"),
        "Control input chattering (N/s)": ("severe", "mild"),
        "Sign changes of u_xy applied, steady (1/s)": ("-", "-"),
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
        "Rows: `max_error_after_first_entry`, `max_error_steady`, `convergence_time`,",
        "`sliding_residual_steady`, `chattering_commanded`, `sign_changes_per_s_steady`, `payload_error_m_steady`,",
        "`hull_distance_steady`.",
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
    why = {kind: missing_reasons(mt) for kind, mt in metrics.items()}
    if any(why.values()):
        lines += ["", "## Why some values are n/a", ""]
        lines += [f"- `{kind}`, `{name}`: {reason}" for kind, w in why.items() for name, reason in w.items()]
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
