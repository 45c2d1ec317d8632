"""PNG plots of a run (matplotlib, Agg canvas, no pyplot global state).

Each function takes a :class:`RunResult` (or a scenario for the topology) and
a file path and writes one figure; :func:`write_plots` writes them all into
a run directory. Plotting never changes the result.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from .metrics import CONVERGENCE_THRESHOLD, Metrics, compute_metrics
from .results import RunResult
from .scenario import Scenario

__all__ = [
    "convex_hull_2d",
    "plot_trajectories",
    "plot_errors",
    "plot_containment",
    "follower_colors",
    "highlighted_follower",
    "plot_mass",
    "plot_inputs",
    "plot_sliding",
    "plot_topology",
    "write_plots",
    "PLOT_FILES",
]

PLOT_FILES = (
    "trajectories.png",
    "errors.png",
    "containment.png",
    "mass.png",
    "inputs.png",
    "sliding.png",
    "topology.png",
)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices (m, 2) of the convex hull of (p, 2) points, counter-clockwise (Andrew's monotone
    chain); a segment or a point when the points are collinear or equal."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


_NOTE_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "alpha": 0.9}


def _figure(rows: int = 1, cols: int = 1, size=(8.0, 5.0), **kw):
    fig = Figure(figsize=size, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path)
    return path


def _title(result: RunResult) -> str:
    sc = result.scenario
    return f"{sc.name}, {sc.controller.kind}, {result.status.value}"


def follower_colors(n: int) -> list:
    """``n`` distinct RGBA colours for followers, none of them black or grey (black is the
    leaders' hull, grey the leaders): tab10 without its grey, then tab20's light shades without
    grey (18 colours), a hue wheel beyond."""
    from matplotlib import colormaps

    tab20 = colormaps["tab20"]
    palette = [tab20(2 * i) for i in range(10) if i != 7] + [tab20(2 * i + 1) for i in range(10) if i != 7]
    if n <= len(palette):
        return palette[:n]
    return [colormaps["hsv"](i / n) for i in range(n)]


def highlighted_follower(result: RunResult) -> int:
    """Index (in follower order) of the follower the plots single out: the one farthest from the
    leaders' hull over the steady window ``t >= T/2`` (ties: the first)."""
    steady = result.t >= 0.5 * result.t[-1]
    d = np.where(np.isfinite(result.hull_distance[steady]), result.hull_distance[steady], -np.inf)
    return int(np.argmax(np.max(d, axis=0))) if d.size else 0


def _worst(a: np.ndarray) -> np.ndarray:
    """Max over the followers (last axis) of (K, nf), ignoring NaN; NaN where every one is NaN."""
    m = np.max(np.where(np.isnan(a), -np.inf, a), axis=-1)
    return np.where(np.isneginf(m), np.nan, m)


def _bins(n: int, target: int = 600) -> int:
    """Samples per bin so that ``n`` samples make at most ``target`` bins."""
    return max(1, int(np.ceil(n / target)))


def _binned(t: np.ndarray, y: np.ndarray, w: int):
    """``y`` (K, nf) in bins of ``w`` samples: bin centre times, min and max over the bin and the
    followers, and the per-follower bin means (nb, nf). NaN samples are ignored."""
    nb = len(t) // w
    if nb == 0:
        return t, np.nanmin(y, axis=1), np.nanmax(y, axis=1), y
    yb = y[: nb * w].reshape(nb, w, -1)
    tb = t[: nb * w].reshape(nb, w).mean(axis=1)
    return tb, np.nanmin(yb, axis=(1, 2)), np.nanmax(yb, axis=(1, 2)), np.nanmean(yb, axis=1)


def _symlog_beyond_bounds(ax, lo: float, hi: float, peak: float) -> None:
    """A symlog y axis linear within the bounds ``[lo, hi]`` and logarithmic beyond, up to
    ``peak``; ticks at 0, the bounds and the decades beyond them."""
    lin = max(abs(lo), abs(hi), 1e-3)
    ax.set_yscale("symlog", linthresh=lin, linscale=2.0)
    decades = [10.0**p for p in range(int(np.floor(np.log10(lin))) + 1, int(np.ceil(np.log10(peak))) + 1)]
    decades = [d for d in decades if d > 3.0 * lin]
    ticks = sorted({0.0, lo, hi, *decades, *(-d for d in decades if lo < 0)})
    ax.set_yticks(ticks, [f"{v:.3g}" for v in ticks])
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_ylim(-1.1 * peak if lo < 0 else min(lo, 0.0) - 0.1 * lin, 1.1 * peak)


def plot_trajectories(result: RunResult, path: str | Path, instants: int = 4) -> Path:
    """x-y paths of followers (coloured), leaders (grey dashed) and the leaders' hull (black) at a
    few instants, with every follower's position at those instants."""
    from matplotlib.lines import Line2D

    fig, ax = _figure(size=(7.5, 6.5))
    ax = ax[0, 0]
    sc = result.scenario
    nf = len(sc.followers)
    colors = follower_colors(nf)
    ks = np.unique(np.linspace(0, result.steps, instants).round().astype(int))
    for i, fid in enumerate(sc.follower_ids):
        c = colors[i]
        ax.plot(result.x[:, i, 0], result.x[:, i, 1], lw=1.0, color=c, label=f"F{fid}")
        ax.plot(result.x[0, i, 0], result.x[0, i, 1], "o", ms=5, mfc="none", mec=c)
        ax.plot(result.x[ks, i, 0], result.x[ks, i, 1], "o", ms=4, color=c, mec="k", mew=0.5, ls="none")
    for j, _lid in enumerate(sc.leader_ids):
        ax.plot(result.x_leaders[:, j, 0], result.x_leaders[:, j, 1], "--", lw=1.0, color="0.55")
    for n, k in enumerate(ks):
        hull = convex_hull_2d(result.x_leaders[k, :, :2])
        closed = np.vstack([hull, hull[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "-", color="k", alpha=0.25 + 0.75 * (n + 1) / len(ks), lw=1.6)
        ax.plot(result.x_leaders[k, :, 0], result.x_leaders[k, :, 1], "s", ms=5, color="0.3")
        ax.annotate(f"t={result.t[k]:.0f}s", hull[0], fontsize=7, color="k")
    follower_handles, _ = ax.get_legend_handles_labels()
    keys = [
        Line2D([], [], color="k", lw=1.6, label="leaders' hull at t (darker: later)"),
        Line2D([], [], color="0.55", ls="--", label="leaders' paths"),
        Line2D([], [], color="0.3", marker="s", ls="none", label="leaders at t"),
        Line2D([], [], color="0.2", marker="o", mfc="none", ls="none", label="followers' start"),
        Line2D([], [], color="0.2", marker="o", mec="k", ls="none", label="followers at t"),
    ]
    ax.set_xlabel("x (m, north)")
    ax.set_ylabel("y (m, east)")
    ax.set_aspect("equal", adjustable="datalim")
    times = ", ".join(f"{result.t[k]:.0f}" for k in ks)
    ax.set_title(f"trajectories ({_title(result)}); hull at t = {times} s", fontsize=10)
    leg = ax.legend(handles=keys, fontsize=7, loc="upper left")
    ax.add_artist(leg)
    ax.legend(handles=follower_handles, fontsize=6, ncol=2 if nf > 6 else 1, loc="upper right", title="followers")
    return _save(fig, path)


def _threshold_and_time(ax, tc: float, what: str) -> None:
    ax.axhline(CONVERGENCE_THRESHOLD, color="k", ls=":", lw=1.0, label=f"eps = {CONVERGENCE_THRESHOLD} m")
    if np.isfinite(tc):
        ax.axvline(tc, color="k", ls="-.", lw=0.9, label=f"{what} {tc:.2f} s")


def plot_errors(result: RunResult, path: str | Path, metrics: Metrics | None = None) -> Path:
    """Containment error norms ||e_i|| per follower and their maximum (log scale), the threshold
    eps and the convergence time."""
    m = metrics if metrics is not None else compute_metrics(result)
    fig, axes = _figure(size=(8.0, 4.8))
    ax = axes[0, 0]
    floor = 1e-6
    colors = follower_colors(len(result.scenario.followers))
    for i, fid in enumerate(result.scenario.follower_ids):
        ax.semilogy(result.t, np.maximum(result.e_norm[:, i], floor), lw=0.6, color=colors[i], label=f"F{fid}")
    ax.semilogy(result.t, np.maximum(_worst(result.e_norm), floor), lw=1.2, color="k", label="max_i")
    _threshold_and_time(ax, m.convergence_time, "convergence_time")
    ax.set_ylabel("||e_i|| (m)")
    ax.set_xlabel("t (s)")
    ax.grid(True, which="both", alpha=0.3)
    conv = "never" if not np.isfinite(m.convergence_time) else f"{m.convergence_time:.2f} s"
    ax.set_title(f"containment errors ({_title(result)}); convergence: {conv}", fontsize=10)
    ax.legend(fontsize=6, ncol=6, loc="upper right")
    return _save(fig, path)


def plot_containment(result: RunResult, path: str | Path, metrics: Metrics | None = None) -> Path:
    """Distance of every follower to the leaders' convex hull (log scale; 0 inside, drawn at the
    floor) with the threshold eps and the hull convergence time, and how many followers are
    within eps (and eps / 10) of the hull over time."""
    m = metrics if metrics is not None else compute_metrics(result)
    fig, axes = _figure(2, 1, size=(8.0, 6.0), sharex=True, height_ratios=(3, 1))
    ax = axes[0, 0]
    floor = 1e-4
    sc = result.scenario
    colors = follower_colors(len(sc.followers))
    d = result.hull_distance
    for i, fid in enumerate(sc.follower_ids):
        ax.semilogy(result.t, np.maximum(d[:, i], floor), lw=0.7, color=colors[i], label=f"F{fid}")
    ax.semilogy(result.t, np.maximum(_worst(d), floor), lw=1.3, color="k", label="max_i")
    _threshold_and_time(ax, m.hull_convergence_time, "hull_convergence_time")
    ax.axhline(floor, color="0.5", lw=0.6)
    ax.set_ylabel("distance to hull (m)")
    ax.grid(True, which="both", alpha=0.3)
    hc = "never" if not np.isfinite(m.hull_convergence_time) else f"{m.hull_convergence_time:.2f} s"
    ax.set_title(
        f"containment ({_title(result)}): hull convergence {hc}, steady max {m.hull_distance_steady:.3g} m",
        fontsize=10,
    )
    ax.text(0.01, 0.03, f"inside the hull (distance 0) drawn at {floor:g} m", transform=ax.transAxes, fontsize=7)
    ax.legend(fontsize=6, ncol=6, loc="upper right")
    within = np.sum(d <= CONVERGENCE_THRESHOLD, axis=1)
    close = np.sum(d <= 0.1 * CONVERGENCE_THRESHOLD, axis=1)
    axes[1, 0].plot(result.t, within, color="k", lw=1.0, label=f"within eps = {CONVERGENCE_THRESHOLD} m")
    axes[1, 0].plot(result.t, close, color="tab:green", lw=1.0, label=f"within {0.1 * CONVERGENCE_THRESHOLD:g} m")
    axes[1, 0].set_ylim(-0.5, len(sc.followers) + 0.5)
    axes[1, 0].set_ylabel("followers")
    axes[1, 0].set_xlabel("t (s)")
    axes[1, 0].grid(True, alpha=0.3)
    axes[1, 0].legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def plot_mass(result: RunResult, path: str | Path) -> Path:
    """True mass m, m / g_i3 and the estimates m_hat (one line per follower)."""
    fig, ax = _figure()
    ax = ax[0, 0]
    sc = result.scenario
    g3 = np.array([sc.vehicle_of(i).effectiveness[2] for i in sc.follower_ids])
    tc = result.t[: result.steps]
    colors = follower_colors(len(sc.followers))
    for i, fid in enumerate(sc.follower_ids):
        ax.plot(tc, result.m_hat[:, i], lw=0.8, alpha=0.85, color=colors[i], label=f"m_hat F{fid}")
    ax.plot(result.t, result.m_true[:, 0], "k-", lw=2, label=f"true m (F{sc.follower_ids[0]})")
    ax.plot(result.t, result.m_true[:, 0] / g3[0], "k--", lw=1.5, label=f"m / g_i3 (F{sc.follower_ids[0]})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("mass (kg)")
    ax.set_title(f"true and estimated mass ({_title(result)})", fontsize=10)
    ax.legend(fontsize=6, ncol=3)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


class _Bands:
    """The readable view of a chattering signal of many followers (one rule for every such plot):
    per bin of ``w`` steps a light band min..max over the followers and the bin, a dark band
    min..max over the followers of their bin means, and one follower's bin means as a line."""

    def __init__(self, result: RunResult, target_bins: int = 300):
        nf = len(result.scenario.followers)
        self.t = result.t[: result.steps]
        self.w = _bins(result.steps, target_bins)
        self.bin_s = self.w * result.dt
        self.i = highlighted_follower(result)
        self.color = follower_colors(nf)[self.i]
        self.fid = result.scenario.follower_ids[self.i]

    def draw(self, ax, y: np.ndarray) -> None:
        """Draw the bands of ``y`` (K, nf) on ``ax``."""
        if len(self.t) == 0:
            return
        tb, lo, hi, means = _binned(self.t, y, self.w)
        ax.fill_between(tb, lo, hi, color="0.8", lw=0, step="mid")
        ax.fill_between(tb, np.min(means, axis=1), np.max(means, axis=1), color="0.55", lw=0, step="mid")
        ax.plot(tb, means[:, self.i], color=self.color, lw=1.0)

    def legend(self, fig, *extra, why: str = "farthest from the hull") -> None:
        """The figure's legend: the bands, the highlighted follower and ``extra`` handles."""
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        keys = [
            Patch(color="0.8", label=f"min..max over followers and {self.bin_s:g} s bins"),
            Patch(color="0.55", label=f"min..max over followers of {self.bin_s:g} s means"),
            Line2D([], [], color=self.color, lw=1.0, label=f"F{self.fid} ({why}), {self.bin_s:g} s means"),
            *extra,
        ]
        fig.legend(handles=keys, loc="outside lower center", ncol=len(keys), fontsize=7)


def plot_inputs(result: RunResult, path: str | Path) -> Path:
    """Forces per axis, applied (left, linear) and commanded (right; symlog when it goes beyond
    three times the bounds: linear within them, logarithmic beyond, so that nothing is clipped),
    drawn as :class:`_Bands`, with the saturation bounds."""
    from matplotlib.lines import Line2D

    sc = result.scenario
    nf, K = len(sc.followers), result.steps
    fig, axes = _figure(3, 2, size=(11.0, 8.0), sharex=True)
    sat = sc.vehicle.saturation
    bands = _Bands(result)
    for col, (series, what) in enumerate(((result.u_applied, "applied"), (result.u_c, "commanded"))):
        for j, axis in enumerate("xyz"):
            ax = axes[j, col]
            if K == 0:
                continue
            bands.draw(ax, series[:, :, j])
            lo_b, hi_b = sat.lower[j], sat.upper[j]
            for b in (lo_b, hi_b):
                ax.axhline(b, color="k", ls="--", lw=0.8)
            peak = float(np.nanmax(np.abs(series[:, :, j])))
            if col == 1 and peak > 3.0 * max(abs(lo_b), abs(hi_b)):
                _symlog_beyond_bounds(ax, lo_b, hi_b, peak)
                scale = "symlog"
            else:  # linear, the bounds and every sample in view
                y0, y1 = min(lo_b, float(np.nanmin(series[:, :, j]))), max(hi_b, float(np.nanmax(series[:, :, j])))
                ax.set_ylim(y0 - 0.08 * (y1 - y0), y1 + 0.08 * (y1 - y0))
                scale = "linear"
            note = (
                f"peak |u_c,{axis}| {peak:.3g} N ({scale} axis)"
                if col
                else f"saturated {100 * float(np.mean(result.saturated[:, :, j])):.1f} % of steps"
            )
            ax.text(0.99, 0.96, note, transform=ax.transAxes, ha="right", va="top", fontsize=7, bbox=_NOTE_BOX)
            ax.set_ylabel(f"u_{axis} {what} (N)")
            ax.grid(True, alpha=0.3, which="both")
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    axes[0, 0].set_title("applied by the actuator (linear axis)", fontsize=9)
    axes[0, 1].set_title("commanded u_c (symlog axis if beyond the bounds: log outside them)", fontsize=9)
    bands.legend(fig, Line2D([], [], color="k", ls="--", lw=0.8, label="saturation bounds"))
    fig.suptitle(f"inputs ({_title(result)}), {nf} followers; nothing clipped", fontsize=10)
    return _save(fig, path)


def plot_sliding(result: RunResult, path: str | Path) -> Path:
    """Sliding variables s per axis, drawn as :class:`_Bands` (symlog: linear within +-0.1)."""
    fig, axes = _figure(3, 1, size=(8.0, 7.0), sharex=True)
    bands = _Bands(result)
    for j in range(3):
        bands.draw(axes[j, 0], result.s[:, :, j])
        axes[j, 0].set_yscale("symlog", linthresh=0.1)
        axes[j, 0].set_ylabel(f"s_{'xyz'[j]}")
        axes[j, 0].grid(True, alpha=0.3, which="both")
    axes[2, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"sliding variables ({_title(result)}); symlog axis, linear within +-0.1", fontsize=10)
    bands.legend(fig)
    return _save(fig, path)


def plot_topology(scenario: Scenario, path: str | Path) -> Path:
    """The communication graph: leaders (squares) and followers (circles) on a circle, arrows
    from sender to receiver labelled with weight and delay when not the default."""
    fig, ax = _figure(size=(6.5, 6.5))
    ax = ax[0, 0]
    ids = list(scenario.follower_ids) + list(scenario.leader_ids)
    n = len(ids)
    ang = np.pi / 2 - 2 * np.pi * np.arange(n) / n
    pos = {vid: (np.cos(a), np.sin(a)) for vid, a in zip(ids, ang)}
    for link in scenario.network.links:
        a, b = pos[link.sender], pos[link.receiver]
        ax.annotate(
            "",
            xy=b,
            xytext=a,
            arrowprops={
                "arrowstyle": "-|>",
                "color": "tab:red" if link.sender in scenario.leader_ids else "0.3",
                "shrinkA": 11,
                "shrinkB": 11,
                "connectionstyle": "arc3,rad=0.12",
                "lw": 1.0,
            },
        )
    for vid, (px, py) in pos.items():
        leader = vid in scenario.leader_ids
        ax.plot(px, py, "s" if leader else "o", ms=18, color="tab:red" if leader else "tab:blue", alpha=0.85)
        ax.text(px, py, str(vid), ha="center", va="center", color="w", fontsize=8, weight="bold")
    from matplotlib.lines import Line2D

    keys = [
        Line2D([], [], marker="s", color="tab:red", ls="none", ms=9, label="leader"),
        Line2D([], [], marker="o", color="tab:blue", ls="none", ms=9, label="follower"),
        Line2D([], [], color="tab:red", label="leader -> follower link"),
        Line2D([], [], color="0.3", label="follower -> follower link"),
    ]
    ax.legend(handles=keys, fontsize=7, loc="lower left")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{scenario.name}: links sender -> receiver (red: leaders), delay {scenario.network.delay} s")
    return _save(fig, path)


def write_plots(result: RunResult, directory: str | Path, metrics: Metrics | None = None) -> list[Path]:
    """All plots of PLOT_FILES into ``directory`` (``metrics``: compute_metrics(result), if known)."""
    metrics = metrics if metrics is not None else compute_metrics(result)
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectories(result, d / "trajectories.png"),
        plot_errors(result, d / "errors.png", metrics),
        plot_containment(result, d / "containment.png", metrics),
        plot_mass(result, d / "mass.png"),
        plot_inputs(result, d / "inputs.png"),
        plot_sliding(result, d / "sliding.png"),
        plot_topology(result.scenario, d / "topology.png"),
    ]
