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

from .metrics import CONVERGENCE_THRESHOLD
from .results import RunResult
from .scenario import Scenario

__all__ = [
    "convex_hull_2d",
    "plot_trajectories",
    "plot_errors",
    "plot_mass",
    "plot_inputs",
    "plot_sliding",
    "plot_topology",
    "write_plots",
    "PLOT_FILES",
]

PLOT_FILES = ("trajectories.png", "errors.png", "mass.png", "inputs.png", "sliding.png", "topology.png")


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


def _figure(rows: int = 1, cols: int = 1, size=(8.0, 5.0)):
    fig = Figure(figsize=size, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path)
    return path


def _title(result: RunResult) -> str:
    sc = result.scenario
    return f"{sc.name}, {sc.controller.kind}, {result.status.value}"


def plot_trajectories(result: RunResult, path: str | Path, instants: int = 4) -> Path:
    """x-y paths of followers (solid) and leaders (dashed) with the leaders' hull at a few instants."""
    fig, ax = _figure(size=(7.0, 6.5))
    ax = ax[0, 0]
    for i, fid in enumerate(result.scenario.follower_ids):
        ax.plot(result.x[:, i, 0], result.x[:, i, 1], lw=1.0, label=f"F{fid}" if i < 12 else None)
        ax.plot(result.x[0, i, 0], result.x[0, i, 1], "o", ms=3, color="k")
    for j, _lid in enumerate(result.scenario.leader_ids):
        ax.plot(result.x_leaders[:, j, 0], result.x_leaders[:, j, 1], "--", lw=1.0, color="0.4")
    ks = np.unique(np.linspace(0, result.steps, instants).round().astype(int))
    for n, k in enumerate(ks):
        hull = convex_hull_2d(result.x_leaders[k, :, :2])
        closed = np.vstack([hull, hull[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "-", color="tab:red", alpha=0.3 + 0.7 * (n + 1) / len(ks), lw=1.5)
        ax.plot(result.x[k, :, 0], result.x[k, :, 1], "k.", ms=4)
        ax.annotate(f"t={result.t[k]:.0f}s", hull[0], fontsize=7, color="tab:red")
    ax.set_xlabel("x (m, north)")
    ax.set_ylabel("y (m, east)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"trajectories ({_title(result)}); red: leaders' hull")
    ax.legend(fontsize=6, ncol=2, loc="best")
    return _save(fig, path)


def plot_errors(result: RunResult, path: str | Path) -> Path:
    """Containment error norms and distances to the hull, log scale."""
    fig, axes = _figure(2, 1, size=(8.0, 6.5))
    floor = 1e-6
    for i, fid in enumerate(result.scenario.follower_ids):
        axes[0, 0].semilogy(result.t, np.maximum(result.e_norm[:, i], floor), lw=0.8, label=f"F{fid}")
        axes[1, 0].semilogy(result.t, np.maximum(result.hull_distance[:, i], floor), lw=0.8)
    for ax, name in ((axes[0, 0], "||e_i|| (m)"), (axes[1, 0], "distance to hull (m)")):
        ax.axhline(CONVERGENCE_THRESHOLD, color="k", ls=":", lw=0.8)
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[1, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"containment errors ({_title(result)}); dotted: {CONVERGENCE_THRESHOLD} m")
    axes[0, 0].legend(fontsize=6, ncol=5)
    return _save(fig, path)


def plot_mass(result: RunResult, path: str | Path) -> Path:
    """True mass m, m / g_i3 and the estimates m_hat."""
    fig, ax = _figure()
    ax = ax[0, 0]
    sc = result.scenario
    g3 = np.array([sc.vehicle_of(i).effectiveness[2] for i in sc.follower_ids])
    tc = result.t[: result.steps]
    for i in range(len(sc.followers)):
        ax.plot(tc, result.m_hat[:, i], lw=0.8, alpha=0.8)
    ax.plot(result.t, result.m_true[:, 0], "k-", lw=2, label="true m")
    ax.plot(result.t, result.m_true[:, 0] / g3[0], "k--", lw=1.5, label="m / g_i3")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("mass (kg)")
    ax.set_title(f"true and estimated mass ({_title(result)}); thin: m_hat per follower")
    ax.legend()
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_inputs(result: RunResult, path: str | Path) -> Path:
    """Applied force per axis (solid), commanded (faint), saturation bounds (dashed)."""
    fig, axes = _figure(3, 1, size=(8.0, 8.0))
    sc = result.scenario
    tc = result.t[: result.steps]
    sat = sc.vehicle.saturation
    for j, name in enumerate(("u_x", "u_y", "u_z")):
        ax = axes[j, 0]
        for i in range(len(sc.followers)):
            ax.plot(tc, result.u_c[:, i, j], lw=0.5, alpha=0.25, color=f"C{i % 10}")
            ax.plot(tc, result.u_applied[:, i, j], lw=0.8, color=f"C{i % 10}")
        for b in (sat.lower[j], sat.upper[j]):
            ax.axhline(b, color="k", ls="--", lw=0.8)
        lo, hi = sat.lower[j], sat.upper[j]
        pad = 0.15 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"{name} (N)")
        ax.grid(True, alpha=0.3)
    axes[2, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"inputs ({_title(result)}); solid applied, faint commanded, dashed bounds")
    return _save(fig, path)


def plot_sliding(result: RunResult, path: str | Path) -> Path:
    """Sliding variables s per axis."""
    fig, axes = _figure(3, 1, size=(8.0, 7.0))
    tc = result.t[: result.steps]
    for j in range(3):
        for i in range(result.s.shape[1]):
            axes[j, 0].plot(tc, result.s[:, i, j], lw=0.7)
        axes[j, 0].set_ylabel(f"s_{'xyz'[j]}")
        axes[j, 0].grid(True, alpha=0.3)
    axes[2, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"sliding variables ({_title(result)})")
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
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{scenario.name}: links sender -> receiver (red: leaders), delay {scenario.network.delay} s")
    return _save(fig, path)


def write_plots(result: RunResult, directory: str | Path) -> list[Path]:
    """All plots of PLOT_FILES into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectories(result, d / "trajectories.png"),
        plot_errors(result, d / "errors.png"),
        plot_mass(result, d / "mass.png"),
        plot_inputs(result, d / "inputs.png"),
        plot_sliding(result, d / "sliding.png"),
        plot_topology(result.scenario, d / "topology.png"),
    ]
