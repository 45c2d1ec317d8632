"""Parameter sweeps: a grid of scenario settings, each point one in-process simulation.

A setting is ``PATH=VALUE``: ``PATH`` a dotted field path of the scenario as written in its TOML
(``controller.k1``, ``clock.duration``, ``followers[2].x0``), ``VALUE`` a TOML value (``2``,
``0.05``, ``"boundary"``, ``[1, 2, 3]``; a bare word is a string). ``network.delay`` sets the
delay of every link (as ``fomuav sim``'s override does). A sweep axis ``PATH=VALUES`` gives the
values as a comma list (``1,2,4``) or a range ``START:STOP:COUNT`` (``COUNT`` points, both ends
included, as ``numpy.linspace``). The grid is the product of the axes, the first axis varying
slowest; settings apply in the order given, after the scenario file.

:func:`run_sweep` runs the points in worker processes (``jobs``), writes one run directory per
point (the same files as ``fomuav sim``) plus ``summary.csv``, ``summary.md`` and a plot of one
metric over the grid, and returns a :class:`SweepResult`. A point that diverges or fails is a row
with its status and message, never dropped.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import multiprocessing
import re
import time
import tomllib
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._procenv import children_environment
from .errors import ConfigError, FomuavError
from .metrics import Metrics
from .scenario import Scenario, parse_scenario, scenario_to_dict

__all__ = [
    "SweepAxis",
    "SweepPoint",
    "SweepResult",
    "parse_setting",
    "parse_axis",
    "apply_settings",
    "grid",
    "run_sweep",
    "run_point",
]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


def _parse_value(text: str, what: str) -> Any:
    text = text.strip()
    if not text:
        raise ConfigError(f"{what}: empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*", text):
            return text  # a bare word: a string (controller.kind=baseline)
        raise ConfigError(f"{what}: {text!r} is not a TOML value") from None


def _split(spec: str, what: str) -> tuple[str, str]:
    if "=" not in spec:
        raise ConfigError(f"{what}: expected PATH=VALUE, got {spec!r}")
    path, value = spec.split("=", 1)
    path = path.strip()
    for part in path.split("."):
        if not _PART.match(part):
            raise ConfigError(f"{what}: {path!r} is not a field path (e.g. controller.k1, followers[0].x0)")
    return path, value


def parse_setting(spec: str) -> tuple[str, Any]:
    """``"controller.k1=2"`` -> ``("controller.k1", 2)`` (ConfigError naming what is wrong)."""
    path, value = _split(spec, "--set")
    return path, _parse_value(value, f"--set {path}")


@dataclass(frozen=True)
class SweepAxis:
    """One swept field: its dotted ``path`` and its ``values`` in order."""

    path: str
    values: tuple

    @property
    def name(self) -> str:
        """The short name used in directory names and tables: the last path part."""
        return self.path.split(".")[-1]


def parse_axis(spec: str) -> SweepAxis:
    """``"controller.k1=1,2,4"`` or ``"network.delay=0.02:0.2:10"`` -> :class:`SweepAxis`."""
    path, text = _split(spec, "--vary")
    what = f"--vary {path}"
    parts = text.split(":")
    if len(parts) == 3 and "," not in text and "[" not in text:
        start, stop, count = (_parse_value(p, what) for p in parts)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (start, stop)):
            raise ConfigError(f"{what}: a range START:STOP:COUNT needs numbers, got {text!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ConfigError(f"{what}: COUNT of {text!r} must be an integer >= 1")
        if count == 1:
            values = (float(start),)
        else:
            values = tuple(float(start) + (float(stop) - float(start)) * i / (count - 1) for i in range(count))
            values = values[:-1] + (float(stop),)  # both ends exactly
        return SweepAxis(path, values)
    values = tuple(_parse_value(v, what) for v in _split_list(text))
    if not values:
        raise ConfigError(f"{what}: no values")
    return SweepAxis(path, values)


def _split_list(text: str) -> list[str]:
    """Split at commas outside brackets and quotes."""
    out, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur))
    return [p for p in out if p.strip()]


def _set_path(data: dict, path: str, value: Any) -> None:
    node: Any = data
    parts = path.split(".")
    walked = []
    for i, part in enumerate(parts):
        name, index = _PART.match(part).groups()
        last = i == len(parts) - 1
        walked.append(part)
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: {'.'.join(walked[:-1])} is not a table")
        if last and index is None:
            node[name] = value
            return
        if name not in node:
            if index is not None:
                raise ConfigError(f"{path}: the scenario has no {name!r}")
            node[name] = {}  # a table left at its defaults (e.g. controller.nn)
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or int(index) >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ConfigError(f"{path}: {name} has {size} entries, no [{index}]")
            if last:
                node[int(index)] = value
                return
            node = node[int(index)]


def apply_settings(sc: Scenario, settings: Sequence[tuple[str, Any]]) -> Scenario:
    """The scenario with each ``(path, value)`` set in order, validated again (ScenarioError names
    the field). ``network.delay`` applies to every link."""
    if not settings:
        return sc
    data = scenario_to_dict(sc)
    for path, value in settings:
        _set_path(data, path, value)
        if path == "network.delay":
            for link in data.get("network", {}).get("links", []):
                link["delay"] = -1.0
    return parse_scenario(data)


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: ``index`` (0-based, grid order), its ``settings`` and its run directory."""

    index: int
    settings: tuple[tuple[str, Any], ...]
    directory: Path

    @property
    def label(self) -> str:
        return " ".join(f"{p.split('.')[-1]}={_fmt_value(v)}" for p, v in self.settings)


def _fmt_value(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _dir_name(index: int, settings) -> str:
    parts = [f"{p.split('.')[-1]}={_fmt_value(v)}" for p, v in settings]
    safe = re.sub(r"[^A-Za-z0-9_.=+-]+", "_", "_".join(parts))[:100]
    return f"point-{index:04d}" + (f"_{safe}" if safe else "")


def grid(axes: Sequence[SweepAxis], out_dir: Path) -> list[SweepPoint]:
    """The points of the product of ``axes`` (first axis slowest), with their run directories."""
    out_dir = Path(out_dir)
    points = []
    for i, values in enumerate(itertools.product(*(a.values for a in axes))):
        settings = tuple((a.path, v) for a, v in zip(axes, values, strict=True))
        points.append(SweepPoint(i, settings, out_dir / _dir_name(i, settings)))
    return points


@dataclass
class PointOutcome:
    """What one point gave: ``status`` (a RunStatus value, or ``failed`` when it raised),
    ``message``, the metrics (dict, None when failed), wall s of the simulation."""

    index: int
    status: str
    message: str = ""
    metrics: dict | None = None
    wall_s: float = math.nan
    real_time_factor: float = math.nan


def run_point(base: dict, settings: tuple, directory: str, plots: bool, csv_out: bool, index: int) -> PointOutcome:
    """Simulate one point and write its run directory (in a worker process). Never raises for a
    point's own failure: it comes back as ``status="failed"`` with the message."""
    from .report import write_run_directory
    from .sim import simulate

    try:
        sc = apply_settings(parse_scenario(base), settings)
        t0 = time.perf_counter()
        result = simulate(sc)
        wall = time.perf_counter() - t0
        result.info["sweep_point"] = index
        metrics, _ = write_run_directory(result, directory, plots=plots, csv=csv_out)
        return PointOutcome(
            index, result.status.value, result.message, metrics.to_dict(), wall, result.info.get("real_time_factor")
        )
    except (FomuavError, ValueError, ArithmeticError) as exc:
        msg = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bug: keep the traceback in the row, never lose the point
        msg = f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=3).strip().splitlines()[-2].strip()}"
    Path(directory).mkdir(parents=True, exist_ok=True)
    (Path(directory) / "error.txt").write_text(msg + "\n")
    return PointOutcome(index, "failed", msg)


def _run_point_star(args) -> PointOutcome:
    return run_point(*args)


@dataclass
class SweepResult:
    """The sweep: its ``axes``, ``points`` and ``outcomes`` (same order), wall time, files."""

    axes: list[SweepAxis]
    points: list[SweepPoint]
    outcomes: list[PointOutcome]
    wall_s: float
    jobs: int
    files: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> list[PointOutcome]:
        """Points that did not complete (diverged, failed, ...)."""
        return [o for o in self.outcomes if o.status != "completed"]


SUMMARY_METRICS = (
    "rms_error",
    "rms_error_steady",
    "convergence_time",
    "max_error_steady",
    "hull_distance_steady",
    "max_u_horizontal_applied",
    "payload_error_m_over_g3",
)


def run_sweep(
    base: Scenario,
    axes: Sequence[SweepAxis],
    out_dir: str | Path,
    *,
    jobs: int = 1,
    metric: str = "rms_error",
    plots: bool = False,
    csv_out: bool = True,
    progress: Callable[[int, int, SweepPoint, PointOutcome], None] | None = None,
) -> SweepResult:
    """Run the grid of ``axes`` on ``base``; see the module docstring. ``jobs`` worker processes
    (1: in this process); ``plots`` the PNGs of every point's run directory; ``metric`` the one
    plotted over the grid (a :class:`~fomuav_link.metrics.Metrics` field)."""
    metric_names = [f.name for f in Metrics.__dataclass_fields__.values()]
    if metric not in metric_names or metric == "status":
        raise ConfigError(f"--metric: {metric!r} is not a metric (one of {', '.join(metric_names[1:])})")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs: must be an integer >= 1, got {jobs!r}")
    if not axes:
        raise ConfigError("--vary: give at least one PATH=VALUES")
    out = Path(out_dir)
    points = grid(axes, out)
    base_data = scenario_to_dict(base)
    for p in points:  # every point's scenario is checked before anything runs (bad input: exit 2)
        apply_settings(base, p.settings)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(base_data, p.settings, str(p.directory), plots, csv_out, p.index) for p in points]
    outcomes: list[PointOutcome | None] = [None] * len(points)
    t0 = time.perf_counter()
    jobs = min(jobs, len(points))
    if jobs == 1:
        results = map(_run_point_star, tasks)
        pool = None
    else:
        with children_environment():  # the workers start here, and read it at their start
            pool = multiprocessing.get_context("spawn").Pool(jobs)
        results = pool.imap_unordered(_run_point_star, tasks)
    try:
        for done, o in enumerate(results, start=1):
            outcomes[o.index] = o
            if progress is not None:
                progress(done, len(points), points[o.index], o)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    res = SweepResult(list(axes), points, [o for o in outcomes if o is not None], time.perf_counter() - t0, jobs)
    res.files = write_summary(res, out, metric)
    return res


def _cell(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def write_summary(res: SweepResult, out: Path, metric: str) -> list[Path]:
    """``summary.csv``, ``summary.md``, ``sweep.json`` and ``sweep_<metric>.png`` in ``out``."""
    names = [a.path for a in res.axes]
    cols = list(dict.fromkeys([metric, *SUMMARY_METRICS]))
    rows = []
    for p, o in zip(res.points, res.outcomes, strict=True):
        m = o.metrics or {}
        rows.append(
            {
                "point": p.index,
                **{a: v for a, v in p.settings},
                "status": o.status,
                **{c: m.get(c) for c in cols},
                "wall_s": o.wall_s,
                "real_time_factor": o.real_time_factor,
                "directory": p.directory.name,
                "message": o.message,
            }
        )
    files = []
    path = out / "summary.csv"
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    files.append(path)
    walls = [o.wall_s for o in res.outcomes if math.isfinite(o.wall_s)]
    header = ["point", *names, "status", *cols, "wall s", "run directory"]
    lines = [
        f"# Sweep over {', '.join(names)} ({len(res.points)} points)",
        "",
        f"{len(res.points)} points on {res.jobs} worker process(es) in {res.wall_s:.1f} s wall; simulation wall "
        f"per point {_cell(min(walls) if walls else None)}-{_cell(max(walls) if walls else None)} s "
        f"(mean {_cell(sum(walls) / len(walls) if walls else None)} s); "
        f"{len(res.failed)} point(s) did not complete (listed, never dropped).",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for r in rows:
        cells = [r["point"], *(_cell(r[a]) for a in names), r["status"], *(_cell(r[c]) for c in cols)]
        cells += [_cell(r["wall_s"]), r["directory"]]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    failed = [r for r in rows if r["status"] != "completed"]
    if failed:
        lines += ["", "## Points that did not complete", ""]
        lines += [f"- point {r['point']} ({r['directory']}): {r['status']}: {r['message'] or '-'}" for r in failed]
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    files.append(path)
    path = out / "sweep.json"
    path.write_text(
        json.dumps(
            {
                "axes": [{"path": a.path, "values": list(a.values)} for a in res.axes],
                "jobs": res.jobs,
                "wall_s": res.wall_s,
                "points": [{k: v for k, v in r.items()} for r in rows],
            },
            indent=1,
            default=str,
        )
        + "\n"
    )
    files.append(path)
    files.append(plot_metric(res, out / f"sweep_{metric}.png", metric))
    return files


def plot_metric(res: SweepResult, path: Path, metric: str) -> Path:
    """``metric`` over the grid: a line per value of the second axis (or one line) against the
    first axis; more than two axes: against the point index. Points that did not complete are
    marked with an x at the bottom of the plot and named in the legend's title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def val(o: PointOutcome) -> float:
        v = (o.metrics or {}).get(metric)
        return float(v) if isinstance(v, (int, float)) and o.status == "completed" else math.nan

    fig, ax = plt.subplots(figsize=(7, 4.5))
    a0 = res.axes[0]
    numeric = all(isinstance(v, (int, float)) for v in a0.values) and len(res.axes) <= 2
    if numeric:
        xs = list(a0.values)
        groups = [None] if len(res.axes) == 1 else list(res.axes[1].values)
        for g_i, g in enumerate(groups):
            stride = len(groups)
            ys = [val(res.outcomes[i * stride + g_i]) for i in range(len(xs))]
            label = None if g is None else f"{res.axes[1].name} = {_fmt_value(g)}"
            ax.plot(xs, ys, "o-", label=label)
        ax.set_xlabel(a0.path)
    else:
        ax.plot([o.index for o in res.outcomes], [val(o) for o in res.outcomes], "o-")
        ax.set_xlabel("point (grid order: " + " x ".join(a.name for a in res.axes) + ")")
    bad = [o.index for o in res.outcomes if o.status != "completed"]
    unit = Metrics.__dataclass_fields__[metric].metadata.get("unit", "")
    ax.set_ylabel(f"{metric} ({unit})" if unit else metric)
    title = f"{metric} over the sweep"
    if bad:
        title += f" - did not complete: points {bad}"
    ax.set_title(title, fontsize=9)
    if len(res.axes) == 2 and numeric:
        ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
