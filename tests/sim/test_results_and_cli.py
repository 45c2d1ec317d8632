"""Results, metrics (against hand-made series), determinism, the wire, divergence, and the CLI end to end."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fomuav_link.errors import ConfigError
from fomuav_link.metrics import compute_metrics, definitions_markdown, metric_definitions
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.plots import PLOT_FILES
from fomuav_link.report import write_run_directory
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


def test_metrics_of_a_hand_made_result():
    m = compute_metrics(_synthetic())
    norm = np.where(np.arange(101) < 50, 1.0, 0.05)
    norm[70] = 0.08
    assert m.rms_error == pytest.approx(math.sqrt(np.mean(norm**2)), rel=1e-12)
    assert m.first_entry_time == pytest.approx(0.5) and m.convergence_time == pytest.approx(0.5)
    assert m.max_error_after_convergence == pytest.approx(0.08)
    assert m.max_error_steady == pytest.approx(0.08)
    assert m.hull_convergence_time == pytest.approx(0.91)
    assert m.hull_distance_final == pytest.approx(0.05)
    assert m.payload_error_m == pytest.approx(0.25)
    assert m.payload_error_m_over_g3 == pytest.approx(abs(2.0 - 1.75 / 0.85))
    assert m.chattering_commanded == pytest.approx(2.0 * 99 / 1.0)
    assert m.chattering_applied == pytest.approx(99 / 1.0)
    assert m.max_u_horizontal_commanded == 1.0 and m.max_u_horizontal_applied == 0.5
    assert m.saturation_share == pytest.approx(0.1) and m.saturation_share_vertical == 0.0
    assert m.sliding_residual_steady == pytest.approx(math.sqrt(3 * 0.01))
    d = json.loads(m.to_json())
    assert set(d) == {n for n, _, _ in metric_definitions()}
    assert all(f"`{n}`" in definitions_markdown() for n in d)
    # a well-formed table: three cells per row (pipes in formulas are escaped)
    assert all(row.replace("\\|", "").count("|") == 4 for row in definitions_markdown().splitlines())


def test_metrics_of_a_run_that_never_converges_are_null_not_numbers():
    r = _synthetic()
    r.e[-1, 0, 0] = 0.5  # the last sample fails the threshold
    m = compute_metrics(r)
    assert math.isnan(m.convergence_time) and json.loads(m.to_json())["convergence_time"] is None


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


def test_fomuav_sim_rejects_a_bad_scenario_with_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[clock]\ndt = -1.0\n')
    proc = subprocess.run([FOMUAV, "sim", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert proc.returncode == 2 and "clock.dt" in proc.stderr
    proc = subprocess.run(
        [FOMUAV, "sim", "--plant", "matlab", "--duration", "0.1", "--out", str(tmp_path / "o")],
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
