"""Results, metrics (against hand-made series), determinism, the wire, divergence, and the CLI end to end."""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.metrics import (
    compute_metrics,
    definitions_markdown,
    metric_definitions,
    metrics_document,
    missing_reasons,
)
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.plots import PLOT_FILES
from fomuav_link.report import run_directory_markdown, undocumented_files, write_run_directory
from fomuav_link.results import RunResult, RunStatus
from fomuav_link.scenario import load_scenario
from fomuav_link.sim import simulate

FOMUAV = str(Path(sys.executable).parent / "fomuav")


def _synthetic(K=100):
    """A hand-made result of example1's 4 followers with known metrics."""
    sc = load_scenario("example1")
    nf, nl = 4, 4
    t = np.arange(K + 1) * 0.01
    norm = np.where(np.arange(K + 1) < 50, 1.0, 0.05)
    norm[70] = 0.08
    e = np.zeros((K + 1, nf, 3))
    e[..., 0] = norm[:, None]
    hull = np.broadcast_to(norm[:, None], (K + 1, nf)).copy()
    hull[90] = 0.5  # leaves the hull once: hull convergence only after it
    u_c = np.zeros((K, nf, 3))
    u_c[:, :, 0] = np.where(np.arange(K) % 2 == 0, 1.0, -1.0)[:, None]
    sat = np.zeros((K, nf, 3), dtype=bool)
    sat[:10, :, 0] = True
    z3 = np.zeros((K + 1, nf, 3))
    return RunResult(
        scenario=sc,
        status=RunStatus.COMPLETED,
        t=t,
        x=z3,
        v=z3,
        e=e,
        ev=z3,
        hull_distance=hull,
        target=z3,
        m_true=np.full((K + 1, nf), 1.75),
        x_leaders=np.zeros((K + 1, nl, 3)),
        v_leaders=np.zeros((K + 1, nl, 3)),
        s=np.full((K, nf, 3), 0.1),
        m_hat=np.full((K, nf), 2.0),
        nn=np.zeros((K, nf, 3)),
        u_c=u_c,
        u_applied=0.5 * u_c,
        saturated=sat,
    )


def test_metrics_that_need_an_absent_series_are_not_measured():
    res = _synthetic()
    res = dataclasses.replace(res, absent=("u_applied", "saturated"))
    m = compute_metrics(res)
    assert set(m.not_measured) == {
        "chattering_applied",
        "sign_changes_per_s_steady",
        "saturation_share",
        "saturation_share_horizontal",
        "saturation_share_vertical",
    }
    assert math.isnan(m.chattering_applied) and m.max_u_horizontal_commanded == 1.0
    assert missing_reasons(m)["chattering_applied"].startswith("not measured: the plant gives no `u_applied`")
    assert json.loads(m.to_json())["not_measured"] == list(m.not_measured)
    with pytest.raises(ConfigError, match="absent"):
        dataclasses.replace(res, absent=("x",))


def test_metrics_of_a_hand_made_result():
    m = compute_metrics(_synthetic())
    norm = np.where(np.arange(101) < 50, 1.0, 0.05)
    norm[70] = 0.08
    assert m.rms_error == pytest.approx(math.sqrt(np.mean(norm**2)), rel=1e-12)
    assert m.first_entry_time == pytest.approx(0.5) and m.convergence_time == pytest.approx(0.5)
    assert m.max_error_after_convergence == pytest.approx(0.08)
    assert m.max_error_after_first_entry == pytest.approx(0.08)
    assert m.max_error_final == pytest.approx(0.05)
    assert m.max_error_steady == pytest.approx(0.08)
    assert m.hull_convergence_time == pytest.approx(0.91)
    assert m.hull_distance_final == pytest.approx(0.05)
    assert m.payload_error_m == pytest.approx(0.25)
    assert m.payload_error_m_over_g3 == pytest.approx(abs(2.0 - 1.75 / 0.85))
    assert m.chattering_commanded == pytest.approx(2.0 * 99 / 1.0)
    assert m.chattering_applied == pytest.approx(99 / 1.0)
    assert m.max_u_horizontal_commanded == 1.0 and m.max_u_vertical_commanded == 0.0
    assert m.saturation_share == pytest.approx(0.1) and m.saturation_share_vertical == 0.0
    assert m.sliding_residual_steady == pytest.approx(math.sqrt(3 * 0.01))
    d = json.loads(m.to_json())
    assert d.pop("not_measured") == []
    assert set(d) == {n for n, _, _ in metric_definitions()}
    assert all(f"`{n}`" in definitions_markdown() for n in d)
    # a well-formed table: three cells per row (pipes in formulas are escaped)
    assert all(row.replace("\\|", "").count("|") == 4 for row in definitions_markdown().splitlines())


def test_metrics_of_a_run_that_never_converges_are_null_not_numbers_and_say_why():
    r = _synthetic()
    r.e[-1, 0, 0] = 0.5  # the last sample fails the threshold
    m = compute_metrics(r)
    assert math.isnan(m.convergence_time) and json.loads(m.to_json())["convergence_time"] is None
    assert math.isnan(m.max_error_after_convergence)  # measured from convergence_time: none
    assert m.max_error_after_first_entry == pytest.approx(0.5)  # the first entry was at 0.5 s
    why = missing_reasons(m)
    assert set(why) == {"convergence_time", "max_error_after_convergence"}
    assert "`max_error_final` = 0.5 m" in why["convergence_time"] and "eps = 0.1 m" in why["convergence_time"]


def test_after_convergence_is_measured_from_the_convergence_time_not_the_first_entry():
    r = _synthetic()
    r.e[60, :, 0] = 0.3  # back above eps after the first entry (0.5 s): convergence only at 0.61 s
    m = compute_metrics(r)
    assert m.first_entry_time == pytest.approx(0.5) and m.convergence_time == pytest.approx(0.61)
    assert m.max_error_after_first_entry == pytest.approx(0.3)
    assert m.max_error_after_convergence == pytest.approx(0.08)  # e[70], after 0.61 s


def test_the_rms_per_in_degree_divides_each_followers_error_by_its_weighted_in_degree():
    r = _synthetic()
    sc = r.scenario
    deg = np.array([sum(ln.weight for ln in sc.network.links if ln.receiver == i) for i in sc.follower_ids])
    assert np.all(deg > 0) and np.ptp(deg) > 0  # example1: followers hear different numbers of neighbours
    en = r.e_norm
    assert compute_metrics(r).rms_error_per_degree == pytest.approx(math.sqrt(np.mean((en / deg) ** 2)), rel=1e-12)
    steady = r.t >= 0.5
    assert compute_metrics(r).rms_error_per_degree_steady == pytest.approx(
        math.sqrt(np.mean((en[steady] / deg) ** 2)), rel=1e-12
    )


def test_final_payload_error_saturation_shares_and_sign_change_rate_on_a_hand_made_result():
    r = _synthetic()  # K = 100 steps of 10 ms, steady window k >= 50
    r.m_hat[-1] = 1.8  # m_true 1.75: 0.05 at the last control step only
    r.saturated[20:25, :, 2] = True  # vertical on 5 % of steps, horizontal (x) on the first 10 %
    k = np.arange(100)
    r.u_applied[:, :, 1] = np.where((k // 2) % 2 == 0, 1.0, -1.0)[:, None]  # y flips every 2nd step
    m = compute_metrics(r)
    assert m.payload_error_m_final == pytest.approx(0.05) and m.payload_error_m == pytest.approx(0.25 - 0.2 / 100)
    assert m.payload_error_m_over_g3_final == pytest.approx(abs(1.8 - 1.75 / 0.85))
    assert m.saturation_share == pytest.approx(0.15)
    assert m.saturation_share_horizontal == pytest.approx(0.10) and m.saturation_share_vertical == pytest.approx(0.05)
    # steady pairs (k, k+1) for k = 50..98: x flips at all 49, y at the 24 odd k
    assert m.sign_changes_per_s_steady == pytest.approx((49 + 24) / (2 * 49) / 0.01)
    r.u_applied[60, 0, 0] = np.nan  # an absent sample is not a measured 0
    assert math.isnan(compute_metrics(r).sign_changes_per_s_steady)


def test_docs_metrics_md_is_generated_from_metrics_py():
    path = Path(__file__).resolve().parents[2] / "docs" / "metrics.md"
    assert path.read_text() == metrics_document(), "regenerate: python -m fomuav_link.metrics > docs/metrics.md"
    for name, _unit, _d in metric_definitions():
        assert f"| `{name}` |" in path.read_text()


def test_result_shapes_are_checked_and_files_round_trip(tmp_path):
    r = _synthetic()
    with pytest.raises(ConfigError, match="u_c: expected shape"):
        RunResult(**{**r.__dict__, "u_c": np.zeros((3, 4, 3))})
    r.save(tmp_path)
    back = RunResult.load(tmp_path)
    assert back.scenario == r.scenario and back.status is RunStatus.COMPLETED
    for name in ("t", "x", "e", "u_c", "saturated", "m_hat", "hull_distance"):
        assert np.array_equal(getattr(back, name), getattr(r, name))
    rows = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert rows[0].startswith("k,t,vehicle,leader,x,y,z") and len(rows) == 1 + 101 * 8


def test_same_scenario_twice_is_bit_identical(make_scenario):
    sc = make_scenario("example1", "ftag", 3.0)
    a, b = simulate(sc), simulate(sc)
    assert compute_metrics(a) == compute_metrics(b)
    for name in ("x", "v", "u_c", "m_hat", "s"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_mavlink_wire_rounds_like_float32_and_no_more(make_scenario):
    sc = make_scenario("example1", "ftag", 2.0, switching="boundary")
    plain, wired = simulate(sc), simulate(sc, wire="mavlink")
    diff = np.max(np.abs(plain.x - wired.x))
    assert 0.0 < diff < 1e-3
    with pytest.raises(ConfigError, match="wire"):
        simulate(sc, wire="serial")


class _FailingPlant(FractionalPlant):
    """A real plant whose state turns non-finite after a few steps (the plant contract, broken)."""

    def step(self, u_c, k):
        out = super().step(u_c, k)
        if k >= 4:
            out.x[1, 2] = math.inf
        return out


@pytest.mark.slow
def test_divergence_ends_the_run_with_a_status_not_an_exception(make_scenario, tmp_path):
    sc = make_scenario("example1", "ftag", 1.0)
    r = simulate(sc, plant=_FailingPlant.from_scenario(sc))
    assert r.status is RunStatus.DIVERGED and "t = 0.050" in r.message
    assert r.steps == 5 and np.all(np.isfinite(r.x[:5]))
    metrics, _files = write_run_directory(r, tmp_path, plots=True, csv=False)
    assert metrics.status == "diverged" and (tmp_path / "report.md").exists()


@pytest.mark.slow
def test_fomuav_sim_end_to_end_writes_the_run_directory(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [FOMUAV, "sim", "example1", "--duration", "1", "--out", str(out), "--controller", "baseline"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    for name in ("scenario.toml", "metrics.json", "timeseries.npz", "timeseries.csv", "report.md", *PLOT_FILES):
        assert (out / name).stat().st_size > 0, name
    assert load_scenario(out / "scenario.toml").controller.kind == "baseline"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and metrics["duration"] == pytest.approx(1.0)
    report = (out / "report.md").read_text()
    assert "rms_error" in report and "![errors](errors.png)" in report
    assert RunResult.load(out).steps == 100
    assert undocumented_files(out) == []  # the run directory is what docs/runs.md says
    assert "[timeseries.npz](timeseries.npz)" in report and "fomuav compare" in report
    # every n/a says why (1 s of Example 1: no convergence yet)
    assert "| n/a |" not in report and "| `convergence_time` | n/a (no convergence: " in report
    assert "convergence never (no convergence: " in proc.stdout


@pytest.mark.slow
def test_fomuav_sim_rejects_a_bad_scenario_with_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[clock]\ndt = -1.0\n')
    proc = subprocess.run([FOMUAV, "sim", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert proc.returncode == 2 and "clock.dt" in proc.stderr
    proc = subprocess.run(
        [FOMUAV, "sim", "--plant", "matlab", "--duration", "0.2", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--plant" in proc.stderr


@pytest.mark.slow
def test_fomuav_compare_end_to_end(tmp_path):
    proc = subprocess.run(
        [FOMUAV, "compare", "example1", "--duration", "0.5", "--out", str(tmp_path), "--no-plots", "--no-csv"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "compare.md").read_text()
    for needle in ("Table 1", "Table 2", "0.061", "22.5", "ours: `ftag`", "ours: `published`", "Metric definitions"):
        assert needle in text
    # 0.5 s: nothing has converged yet, and each n/a says why
    assert "- `ftag`, `convergence_time`: no convergence: " in text
    data = json.loads((tmp_path / "compare.json").read_text())
    assert set(data) == {"ftag", "baseline", "published"}
    assert all((tmp_path / k / "metrics.json").exists() for k in data)


def test_the_simulator_drives_the_fmu_plant_like_the_python_plant(make_scenario):
    from fomuav_link.fmu import plant as fmu_plant  # our own package: fail, never skip

    sc = make_scenario("example1", "ftag", 0.5, switching="boundary")
    with fmu_plant.FMUPlant(None, sc) as plant:
        via_fmu = simulate(sc, plant=plant)
    via_python = simulate(sc)
    assert via_fmu.status is RunStatus.COMPLETED
    assert np.max(np.abs(via_fmu.x - via_python.x)) < 1e-9


def test_the_simulators_slot_lookup_is_network_slot_states(make_scenario):
    from fomuav_link.network import HistoryRing, Topology, build_slot_table, slot_states
    from fomuav_link.sim import _SlotQuery

    sc = make_scenario("example2", "ftag", 1.0)
    d = sc.network
    topo = Topology.from_scenario(sc)
    table = build_slot_table(topo)
    ring = HistoryRing(sc.clock.dt, d.delay + 0.05, 12)
    rng = np.random.default_rng(3)
    fast = _SlotQuery(table, sc.clock.dt)
    for k in range(30):
        ring.add(k, rng.normal(size=(12, 3)), rng.normal(size=(12, 3)))
        for a, b in zip(fast(ring, k), slot_states(ring, table, k)):
            assert np.array_equal(a, b)


def test_plot_colours_are_distinct_and_never_the_hulls_black_or_the_leaders_grey():
    from matplotlib.colors import to_rgb

    from fomuav_link.plots import follower_colors

    for n in (4, 10, 18, 25):
        rgb = [to_rgb(c) for c in follower_colors(n)]
        assert len(set(rgb)) == n
        assert all(max(c) - min(c) > 0.05 for c in rgb), "a grey or black follower colour"


def test_the_plots_single_out_the_follower_farthest_from_the_hull_in_steady_state():
    from fomuav_link.plots import highlighted_follower

    r = _synthetic()
    r.hull_distance[:, 2] += 0.01  # follower 2 farthest in the steady window
    r.hull_distance[:10, 1] = 5.0  # follower 1 far only in the transient
    assert highlighted_follower(r) == 2


def test_docs_runs_md_lists_the_run_directory_from_run_files():
    text = (Path(__file__).resolve().parents[2] / "docs" / "runs.md").read_text()
    begin = "<!-- run-files:begin (generated from fomuav_link.report.RUN_FILES) -->\n"
    table = text.split(begin, 1)[1].split("<!-- run-files:end -->", 1)[0]
    assert table == run_directory_markdown() + "\n"


def test_a_run_directory_without_plots_does_not_import_matplotlib(tmp_path):
    """matplotlib's import is ~0.4 s of CPU: a run written with plots=False (``--no-plots``, the
    sweep's points) does not pay it. In a fresh interpreter, so that no other test imported it."""
    code = (
        "import sys\n"
        "from fomuav_link.report import write_run_directory\n"
        "from fomuav_link.scenario import apply_overrides, load_scenario\n"
        "from fomuav_link.sim import simulate\n"
        "res = simulate(apply_overrides(load_scenario('example1'), duration=0.5))\n"
        f"write_run_directory(res, {str(tmp_path)!r}, plots=False)\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    assert (tmp_path / "report.md").exists()
