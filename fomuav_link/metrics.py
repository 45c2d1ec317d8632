"""Run metrics, each defined once: here, in code, with its definition beside it.

Every metric is a function of a :class:`~fomuav_link.results.RunResult`. The
table below (generated from the field metadata of :class:`Metrics`, so code
and text cannot drift) is what the README and every ``report.md`` show.
Notation: ``T`` the last time of the run, ``||.||`` the Euclidean norm over
the three axes, ``e_i`` follower i's containment error (with the
controller's own leader sign), "steady window" ``t >= T/2``, threshold
``eps = 0.1 m``. Averages run over every sample in the window and every
follower. A metric that cannot be computed (e.g. a convergence time of a run
that never converges) is NaN, written ``null`` in JSON.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .results import RunResult

__all__ = [
    "CONVERGENCE_THRESHOLD",
    "Metrics",
    "compute_metrics",
    "metric_definitions",
    "definitions_markdown",
    "markdown_cell",
]

CONVERGENCE_THRESHOLD = 0.1  # m


def _m(unit: str, definition: str) -> dict:
    return {"unit": unit, "definition": definition}


@dataclass(frozen=True)
class Metrics:
    """The metrics of one run (definitions in the field metadata; see the module docstring)."""

    status: str = field(metadata=_m("", "why the run ended (completed, diverged, ...)"))
    duration: float = field(metadata=_m("s", "simulated time T reached"))
    rms_error: float = field(metadata=_m("m", "sqrt(mean over t in [0, T] and i of ||e_i(t)||^2)"))
    rms_error_steady: float = field(metadata=_m("m", "the same over the steady window t >= T/2"))
    first_entry_time: float = field(metadata=_m("s", "first t with max_i ||e_i(t)|| <= eps"))
    convergence_time: float = field(
        metadata=_m("s", "first t_c with max_i ||e_i(t)|| <= eps for every t in [t_c, T] (entry and staying)")
    )
    max_error_after_convergence: float = field(
        metadata=_m("m", "max over t >= first_entry_time and i of ||e_i(t)|| (payload-change excursions)")
    )
    max_error_steady: float = field(metadata=_m("m", "max over t >= T/2 and i of ||e_i(t)||"))
    hull_convergence_time: float = field(
        metadata=_m("s", "first t_c with max_i dist(x_i(t), hull of leaders(t)) <= eps for every t in [t_c, T]")
    )
    hull_distance_steady: float = field(metadata=_m("m", "max over t >= T/2 and i of dist(x_i(t), leaders' hull)"))
    hull_distance_final: float = field(metadata=_m("m", "max over i of dist(x_i(T), leaders' hull)"))
    max_u_horizontal_applied: float = field(metadata=_m("N", "max over t, i of |u_x|, |u_y| applied by the actuator"))
    max_u_vertical_applied: float = field(metadata=_m("N", "max over t, i of u_z applied"))
    max_u_horizontal_commanded: float = field(metadata=_m("N", "max over t, i of |u_c,x|, |u_c,y| commanded"))
    max_u_vertical_commanded: float = field(metadata=_m("N", "max over t, i of |u_c,z| commanded"))
    payload_error_m: float = field(metadata=_m("kg", "mean over t in [0, T) and i of |m_hat_i - m_i|"))
    payload_error_m_over_g3: float = field(
        metadata=_m("kg", "mean over t in [0, T) and i of |m_hat_i - m_i / g_i3| (what the vertical loop identifies)")
    )
    payload_error_m_steady: float = field(metadata=_m("kg", "mean |m_hat_i - m_i| over the steady window"))
    payload_error_m_over_g3_steady: float = field(
        metadata=_m("kg", "mean |m_hat_i - m_i / g_i3| over the steady window")
    )
    sliding_residual_steady: float = field(metadata=_m("m", "sqrt(mean over t >= T/2 and i of ||s_i(t)||^2)"))
    chattering_commanded: float = field(
        metadata=_m("N/s", "total variation of u_c per second: sum_k sum_axes |u_c(k+1) - u_c(k)| / T, mean over i")
    )
    chattering_applied: float = field(metadata=_m("N/s", "the same for the applied force"))
    saturation_share: float = field(metadata=_m("1", "share of (step, follower) with at least one axis saturated"))
    saturation_share_vertical: float = field(
        metadata=_m("1", "share of (step, follower) with the vertical axis saturated")
    )

    def to_dict(self) -> dict:
        """Plain dict; NaN becomes None."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}

    def to_json(self) -> str:
        """JSON text (NaN written as null)."""
        return json.dumps(self.to_dict(), indent=2)


def metric_definitions() -> list[tuple[str, str, str]]:
    """(name, unit, definition) of every metric, in table order."""
    return [(f.name, f.metadata["unit"], f.metadata["definition"]) for f in fields(Metrics)]


def markdown_cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell (pipes escaped)."""
    return text.replace("|", "\\|")


def definitions_markdown() -> str:
    """The definition table as Markdown."""
    rows = ["| metric | unit | definition |", "|---|---|---|"]
    rows += [f"| `{n}` | {u} | {markdown_cell(d)} |" for n, u, d in metric_definitions()]
    return "\n".join(rows)


__doc__ += "\n" + definitions_markdown() + "\n"


def _first_entry(t: np.ndarray, ok: np.ndarray) -> float:
    idx = np.flatnonzero(ok)
    return float(t[idx[0]]) if idx.size else math.nan


def _hold_time(t: np.ndarray, ok: np.ndarray) -> float:
    """First time from which ``ok`` holds to the end (NaN if the last sample fails)."""
    if ok.size == 0 or not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(t[0]) if bad.size == 0 else float(t[bad[-1] + 1])


def _nanmax(a: np.ndarray) -> float:
    a = a[np.isfinite(a)] if a.size else a
    return float(np.max(a)) if a.size else math.nan


def _rms(a: np.ndarray) -> float:
    # a diverged run's last row may be non-finite: the RMS is over the finite samples
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a**2))) if a.size else math.nan


def _mean(a: np.ndarray) -> float:
    return float(np.mean(a)) if a.size else math.nan


def compute_metrics(result: RunResult, threshold: float = CONVERGENCE_THRESHOLD) -> Metrics:
    """All metrics of ``result`` (``threshold`` is eps, m)."""
    t = result.t
    T = float(t[-1])
    steps = result.steps
    en = result.e_norm  # (K+1, nf)
    worst = np.max(en, axis=1)
    worst = np.where(np.isfinite(worst), worst, np.inf)
    steady = t >= 0.5 * T
    ok = worst <= threshold
    first = _first_entry(t, ok)
    after = t >= first if math.isfinite(first) else np.zeros_like(ok)
    hull_worst = np.max(result.hull_distance, axis=1)
    hull_worst = np.where(np.isfinite(hull_worst), hull_worst, np.inf)

    tc = t[:steps]
    steady_c = tc >= 0.5 * T
    ua, uc = result.u_applied, result.u_c
    g3 = np.array([result.scenario.vehicle_of(i).effectiveness[2] for i in result.scenario.follower_ids])
    m_true = result.m_true[:steps]
    err_m = np.abs(result.m_hat - m_true)
    err_mg = np.abs(result.m_hat - m_true / g3[None, :])

    def tv(u: np.ndarray) -> float:
        if steps < 2 or T <= 0:
            return math.nan
        return float(np.mean(np.sum(np.abs(np.diff(u, axis=0)), axis=(0, 2)))) / T

    sat = result.saturated
    return Metrics(
        status=result.status.value,
        duration=T,
        rms_error=_rms(en),
        rms_error_steady=_rms(en[steady]),
        first_entry_time=first,
        convergence_time=_hold_time(t, ok),
        max_error_after_convergence=_nanmax(worst[after]) if np.any(after) else math.nan,
        max_error_steady=_nanmax(worst[steady]),
        hull_convergence_time=_hold_time(t, hull_worst <= threshold),
        hull_distance_steady=_nanmax(hull_worst[steady]),
        hull_distance_final=float(hull_worst[-1]),
        max_u_horizontal_applied=_nanmax(np.abs(ua[..., :2])),
        max_u_vertical_applied=_nanmax(ua[..., 2]),
        max_u_horizontal_commanded=_nanmax(np.abs(uc[..., :2])),
        max_u_vertical_commanded=_nanmax(np.abs(uc[..., 2])),
        payload_error_m=_mean(err_m),
        payload_error_m_over_g3=_mean(err_mg),
        payload_error_m_steady=_mean(err_m[steady_c]),
        payload_error_m_over_g3_steady=_mean(err_mg[steady_c]),
        sliding_residual_steady=float(np.sqrt(np.mean(np.sum(result.s[steady_c] ** 2, axis=-1))))
        if np.any(steady_c)
        else math.nan,
        chattering_commanded=tv(uc),
        chattering_applied=tv(ua),
        saturation_share=_mean(np.any(sat, axis=-1)) if steps else math.nan,
        saturation_share_vertical=_mean(sat[..., 2]) if steps else math.nan,
    )
