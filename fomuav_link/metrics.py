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

A metric that needs a series the plant did not give (``RunResult.absent``, e.g.
the applied force of a swapped FMU without ``u_x..z`` outputs; field metadata
``needs``) is NaN too and named in ``Metrics.not_measured``: reports write
"not measured".
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from .results import RunResult

__all__ = [
    "CONVERGENCE_THRESHOLD",
    "Metrics",
    "compute_metrics",
    "metric_definitions",
    "missing_reasons",
    "unmeasured",
    "metric_value_text",
    "NOT_MEASURED",
    "in_degrees",
    "metrics_document",
    "definitions_markdown",
    "markdown_cell",
]

CONVERGENCE_THRESHOLD = 0.1  # m


_NO_SAMPLES = "no finite samples in its window (status {status}, {duration} s simulated)"


def _m(unit: str, definition: str, missing: str = _NO_SAMPLES, needs: tuple[str, ...] = ()) -> dict:
    """Field metadata: unit, definition, why the value can be missing (NaN), a template
    formatted with the metrics' own values, and the RunResult series it ``needs`` that a plant
    may leave absent (``RunResult.absent``: then it is "not measured")."""
    return {"unit": unit, "definition": definition, "missing": missing, "needs": needs}


NOT_MEASURED = "not measured"


_NEVER_ENTERED = "max_i ||e_i|| never came within eps = {eps} m"
_NOT_CONVERGED = (
    "no convergence: max_i ||e_i|| is above eps = {eps} m at the end (`max_error_final` = {max_error_final} m)"
)


@dataclass(frozen=True)
class Metrics:
    """The metrics of one run (definitions in the field metadata; see the module docstring)."""

    status: str = field(metadata=_m("", "why the run ended (completed, diverged, ...)", missing=""))
    duration: float = field(metadata=_m("s", "simulated time T reached", missing=""))
    rms_error: float = field(metadata=_m("m", "sqrt(mean over t in [0, T] and i of ||e_i(t)||^2)"))
    rms_error_steady: float = field(metadata=_m("m", "the same over the steady window t >= T/2"))
    rms_error_per_degree: float = field(
        metadata=_m(
            "m",
            "sqrt(mean over t in [0, T] and i of (||e_i(t)|| / d_i)^2), d_i = sum_j a_ij + sum_k b_ik the "
            "weighted in-degree: e_i / d_i is x_i minus the weighted mean of what it hears, so it does not "
            "grow with the number of neighbours as e_i does",
        )
    )
    rms_error_per_degree_steady: float = field(metadata=_m("m", "the same over the steady window t >= T/2"))
    first_entry_time: float = field(metadata=_m("s", "first t with max_i ||e_i(t)|| <= eps", missing=_NEVER_ENTERED))
    convergence_time: float = field(
        metadata=_m(
            "s",
            "first t_c with max_i ||e_i(t)|| <= eps for every t in [t_c, T] (entry and staying)",
            missing=_NOT_CONVERGED,
        )
    )
    max_error_after_first_entry: float = field(
        metadata=_m(
            "m",
            "max over t >= first_entry_time and i of ||e_i(t)|| (excursions after the first entry, "
            "e.g. at a payload change)",
            missing=_NEVER_ENTERED,
        )
    )
    max_error_after_convergence: float = field(
        metadata=_m(
            "m",
            "max over t >= convergence_time and i of ||e_i(t)|| (<= eps by the definition of convergence_time)",
            missing=_NOT_CONVERGED,
        )
    )
    max_error_steady: float = field(metadata=_m("m", "max over t >= T/2 and i of ||e_i(t)||"))
    max_error_final: float = field(metadata=_m("m", "max over i of ||e_i(T)||"))
    hull_convergence_time: float = field(
        metadata=_m(
            "s",
            "first t_c with max_i dist(x_i(t), hull of leaders(t)) <= eps for every t in [t_c, T]",
            missing="a follower is farther than eps = {eps} m from the leaders' hull at the end "
            "(`hull_distance_final` = {hull_distance_final} m)",
        )
    )
    hull_distance_steady: float = field(metadata=_m("m", "max over t >= T/2 and i of dist(x_i(t), leaders' hull)"))
    hull_distance_final: float = field(metadata=_m("m", "max over i of dist(x_i(T), leaders' hull)"))
    max_u_horizontal_commanded: float = field(
        metadata=_m("N", "max over t, i of |u_c,x|, |u_c,y| commanded (what the controller asks before saturation)")
    )
    max_u_vertical_commanded: float = field(metadata=_m("N", "max over t, i of |u_c,z| commanded"))
    saturation_share: float = field(
        metadata=_m("1", "share of (step, follower) with at least one axis saturated", needs=("saturated",))
    )
    saturation_share_horizontal: float = field(
        metadata=_m("1", "share of (step, follower) with the x or y axis saturated", needs=("saturated",))
    )
    saturation_share_vertical: float = field(
        metadata=_m("1", "share of (step, follower) with the vertical axis saturated", needs=("saturated",))
    )
    payload_error_m: float = field(
        metadata=_m("kg", "mean over t in [0, T) and i of |m_hat_i - m_i|", needs=("m_true",))
    )
    payload_error_m_steady: float = field(
        metadata=_m("kg", "mean |m_hat_i - m_i| over the steady window", needs=("m_true",))
    )
    payload_error_m_final: float = field(
        metadata=_m("kg", "mean over i of |m_hat_i - m_i| at the last control step", needs=("m_true",))
    )
    payload_error_m_over_g3: float = field(
        metadata=_m(
            "kg",
            "mean over t in [0, T) and i of |m_hat_i - m_i / g_i3| (what the vertical loop identifies)",
            needs=("m_true",),
        )
    )
    payload_error_m_over_g3_steady: float = field(
        metadata=_m("kg", "mean |m_hat_i - m_i / g_i3| over the steady window", needs=("m_true",))
    )
    payload_error_m_over_g3_final: float = field(
        metadata=_m("kg", "mean over i of |m_hat_i - m_i / g_i3| at the last control step", needs=("m_true",))
    )
    sliding_residual_steady: float = field(metadata=_m("m", "sqrt(mean over t >= T/2 and i of ||s_i(t)||^2)"))
    chattering_commanded: float = field(
        metadata=_m("N/s", "total variation of u_c per second: sum_k sum_axes |u_c(k+1) - u_c(k)| / T, mean over i")
    )
    chattering_applied: float = field(metadata=_m("N/s", "the same for the applied force", needs=("u_applied",)))
    sign_changes_per_s_steady: float = field(
        metadata=_m(
            "1/s",
            "sign changes of the applied horizontal force per second over the steady window: the number of "
            "steps k (t_k >= T/2) with u_j(k) u_j(k+1) < 0, divided by the window's length, mean over i and "
            "j in {x, y} (a bang-bang force at every step: 1/dt)",
            needs=("u_applied",),
        )
    )

    not_measured: tuple[str, ...] = field(default=(), metadata={"internal": True})

    def to_dict(self) -> dict:
        """Plain dict; NaN becomes None; ``not_measured`` a list of metric names."""
        d = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}
        d["not_measured"] = list(self.not_measured)
        return d

    def to_json(self) -> str:
        """JSON text (NaN written as null)."""
        return json.dumps(self.to_dict(), indent=2)


def missing_reasons(metrics: Metrics, threshold: float = CONVERGENCE_THRESHOLD) -> dict[str, str]:
    """Why each missing (NaN) metric of ``metrics`` is missing: name -> sentence."""
    values = {
        k: ("n/a" if v is None else (f"{v:.3g}" if isinstance(v, float) else v)) for k, v in metrics.to_dict().items()
    }
    values["eps"] = f"{threshold:g}"
    out = {
        f.name: f.metadata["missing"].format(**values)
        for f in _metric_fields()
        if isinstance(getattr(metrics, f.name), float) and not math.isfinite(getattr(metrics, f.name))
    }
    for name in metrics.not_measured:
        gone = ", ".join(f"`{n}`" for n in _NEEDS[name])
        out[name] = f"{NOT_MEASURED}: the plant gives no {gone} (RunResult.absent)"
    return out


def _metric_fields():
    return [f for f in fields(Metrics) if "unit" in f.metadata]


_NEEDS = {f.name: f.metadata.get("needs", ()) for f in fields(Metrics)}


def unmeasured(absent) -> tuple[str, ...]:
    """Names of the metrics that need one of the ``absent`` series (RunResult.absent)."""
    gone = set(absent)
    return tuple(name for name, needs in _NEEDS.items() if gone.intersection(needs))


def metric_value_text(metrics: Metrics, name: str, fmt=None) -> str:
    """A metric for a table or a console line: "not measured" when its input series was absent,
    else ``fmt(value)`` (default ``%.4g``)."""
    if name in metrics.not_measured:
        return NOT_MEASURED
    value = getattr(metrics, name)
    return fmt(value) if fmt is not None else f"{value:.4g}"


def metric_definitions() -> list[tuple[str, str, str]]:
    """(name, unit, definition) of every metric, in table order."""
    return [(f.name, f.metadata["unit"], f.metadata["definition"]) for f in _metric_fields()]


def markdown_cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell (pipes escaped)."""
    return text.replace("|", "\\|")


def definitions_markdown() -> str:
    """The definition table as Markdown."""
    rows = ["| metric | unit | definition |", "|---|---|---|"]
    rows += [f"| `{n}` | {u} | {markdown_cell(d)} |" for n, u, d in metric_definitions()]
    return "\n".join(rows)


def metrics_document() -> str:
    """The text of ``docs/metrics.md``, generated from the field metadata of :class:`Metrics`
    (``python -m fomuav_link.metrics > docs/metrics.md``; a test checks the file matches)."""
    notation = __doc__.split("Notation: ", 1)[1].split("\n\n", 1)[0]
    eps = CONVERGENCE_THRESHOLD
    lines = [
        "# Metrics",
        "",
        "<!-- generated by `python -m fomuav_link.metrics > docs/metrics.md` from fomuav_link/metrics.py;",
        "     edit the definitions there, not here (tests/sim/test_results_and_cli.py checks this file) -->",
        "",
        "Every run (`fomuav sim`, `fomuav run`, each controller of `fomuav compare`) computes these",
        "from its time series and writes them to `metrics.json` (missing values as `null`) and",
        "`report.md` (missing values as `n/a`, each with its reason).",
        "",
        "Notation: " + " ".join(notation.split()),
        "",
        "| metric | unit | definition | n/a when |",
        "|---|---|---|---|",
    ]
    for f in _metric_fields():
        why = re.sub(r"\{(\w+)\}", lambda g: f"{eps:g}" if g[1] == "eps" else "...", f.metadata["missing"]) or "-"
        lines.append(
            f"| `{f.name}` | {f.metadata['unit']} | {markdown_cell(f.metadata['definition'])} | {markdown_cell(why)} |"
        )
    return "\n".join(lines) + "\n"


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


def in_degrees(result: RunResult) -> np.ndarray:
    """Weighted in-degree ``d_i = sum_j a_ij + sum_k b_ik`` of every follower, (nf,) in follower order."""
    from .network.topology import Topology

    return np.diag(Topology.from_scenario(result.scenario).L1).copy()


def _sign_change_rate(u: np.ndarray, window: np.ndarray, dt: float) -> float:
    """Sign changes per second of ``u`` (K, nf, naxes) between consecutive steps inside ``window``
    (K,) bool, mean over followers and axes (a NaN sample makes the result NaN)."""
    w = window[:-1] & window[1:]
    n = int(np.count_nonzero(w))
    if n == 0:
        return math.nan
    flips = (u[:-1] * u[1:] < 0)[w]
    if not np.all(np.isfinite(u[:-1][w])) or not np.all(np.isfinite(u[1:][w])):
        return math.nan
    return float(np.mean(flips)) / dt


def compute_metrics(result: RunResult, threshold: float = CONVERGENCE_THRESHOLD) -> Metrics:
    """All metrics of ``result`` (``threshold`` is eps, m)."""
    t = result.t
    T = float(t[-1])
    steps = result.steps
    en = result.e_norm  # (K+1, nf)
    en_deg = en / in_degrees(result)[None, :]
    worst = np.max(en, axis=1)
    worst = np.where(np.isfinite(worst), worst, np.inf)
    steady = t >= 0.5 * T
    ok = worst <= threshold
    first = _first_entry(t, ok)
    conv = _hold_time(t, ok)
    hull_worst = np.max(result.hull_distance, axis=1)
    hull_worst = np.where(np.isfinite(hull_worst), hull_worst, np.inf)

    def max_from(t0: float) -> float:
        return _nanmax(worst[t >= t0]) if math.isfinite(t0) else math.nan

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
    gone = unmeasured(result.absent)
    metrics = Metrics(
        status=result.status.value,
        duration=T,
        rms_error=_rms(en),
        rms_error_steady=_rms(en[steady]),
        rms_error_per_degree=_rms(en_deg),
        rms_error_per_degree_steady=_rms(en_deg[steady]),
        first_entry_time=first,
        convergence_time=conv,
        max_error_after_first_entry=max_from(first),
        max_error_after_convergence=max_from(conv),
        max_error_steady=_nanmax(worst[steady]),
        max_error_final=float(np.max(en[-1])) if np.all(np.isfinite(en[-1])) else math.nan,
        hull_convergence_time=_hold_time(t, hull_worst <= threshold),
        hull_distance_steady=_nanmax(hull_worst[steady]),
        hull_distance_final=float(hull_worst[-1]),
        max_u_horizontal_commanded=_nanmax(np.abs(uc[..., :2])),
        max_u_vertical_commanded=_nanmax(np.abs(uc[..., 2])),
        saturation_share=_mean(np.any(sat, axis=-1)) if steps else math.nan,
        saturation_share_horizontal=_mean(np.any(sat[..., :2], axis=-1)) if steps else math.nan,
        saturation_share_vertical=_mean(sat[..., 2]) if steps else math.nan,
        payload_error_m=_mean(err_m),
        payload_error_m_steady=_mean(err_m[steady_c]),
        payload_error_m_final=_mean(err_m[-1]) if steps else math.nan,
        payload_error_m_over_g3=_mean(err_mg),
        payload_error_m_over_g3_steady=_mean(err_mg[steady_c]),
        payload_error_m_over_g3_final=_mean(err_mg[-1]) if steps else math.nan,
        sliding_residual_steady=float(np.sqrt(np.mean(np.sum(result.s[steady_c] ** 2, axis=-1))))
        if np.any(steady_c)
        else math.nan,
        chattering_commanded=tv(uc),
        chattering_applied=tv(ua),
        sign_changes_per_s_steady=_sign_change_rate(ua[..., :2], steady_c, result.dt) if steps else math.nan,
    )
    return replace(metrics, **{n: math.nan for n in gone}, not_measured=gone) if gone else metrics


if __name__ == "__main__":
    print(metrics_document(), end="")
