"""``fomuav sweep``: a grid of points equals the same runs of ``fomuav sim``; bad input named;
points that do not complete are reported, never dropped."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from fomuav_link.cli import main
from fomuav_link.errors import ConfigError
from fomuav_link.scenario import load_scenario
from fomuav_link.sweep import apply_settings, parse_axis, parse_setting


def _npz(d):
    with np.load(d / "timeseries.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.mark.slow
def test_a_four_point_sweep_equals_four_sim_runs(tmp_path, capsys):
    out = tmp_path / "sweep"
    rc = main(
        ["sweep", "example2", "--duration", "1.5", "--vary", "controller.k1=2,4", "--vary",
         "network.delay=0.05:0.1:2", "--jobs", "2", "--no-plots", "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert rc == 0
    with open(out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["controller.k1"], r["network.delay"]) for r in rows] == [
        ("2", "0.05"), ("2", "0.1"), ("4", "0.05"), ("4", "0.1")
    ]  # fmt: skip
    assert (out / "sweep_rms_error.png").stat().st_size > 0
    assert "4 points on 2 worker process(es)" in (out / "summary.md").read_text()
    for r in rows:
        sim_dir = tmp_path / f"sim{r['point']}"
        rc = main(
            ["sim", "example2", "--duration", "1.5", "--set", f"controller.k1={r['controller.k1']}",
             "--set", f"network.delay={r['network.delay']}", "--no-plots", "--quiet", "--out", str(sim_dir)]
        )  # fmt: skip
        assert rc == 0
        point_dir = out / r["directory"]
        a, b = _npz(point_dir), _npz(sim_dir)
        assert sorted(a) == sorted(b)
        for key in a:  # info_json holds wall times
            if key != "info_json":
                assert a[key].tobytes() == b[key].tobytes(), key
        assert json.loads((point_dir / "metrics.json").read_text()) == json.loads(
            (sim_dir / "metrics.json").read_text()
        )
        assert (point_dir / "scenario.toml").read_text() == (sim_dir / "scenario.toml").read_text()
        assert float(r["rms_error"]) == json.loads((sim_dir / "metrics.json").read_text())["rms_error"]
    # the points differ from each other (the settings took effect)
    assert len({float(r["rms_error"]) for r in rows}) == 4


def test_points_that_do_not_complete_are_reported_not_dropped(tmp_path):
    out = tmp_path / "sweep"
    rc = main(
        ["sweep", "example2", "--duration", "0.5", "--vary", "followers[0].x0=[-5.5, 2.7, 1.0],[2000.0, 0.0, 1.0]",
         "--jobs", "1", "--no-plots", "--quiet", "--metric", "hull_distance_final", "--out", str(out)]
    )  # fmt: skip
    assert rc == 1
    with open(out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["completed", "diverged"]
    md = (out / "summary.md").read_text()
    assert "did not complete" in md and "point 1" in md
    assert (out / "sweep_hull_distance_final.png").is_file()


def test_settings_and_axes_parse_and_name_what_is_wrong():
    assert parse_setting("controller.k1=4") == ("controller.k1", 4)
    assert parse_setting("controller.switching=boundary") == ("controller.switching", "boundary")
    assert parse_axis("network.delay=0.02:0.2:10").values[0] == 0.02
    assert parse_axis("network.delay=0.02:0.2:10").values[-1] == 0.2
    assert len(parse_axis("network.delay=0.02:0.2:10").values) == 10
    assert parse_axis("followers[0].x0=[0, 0, 1],[1, 1, 1]").values == ([0, 0, 1], [1, 1, 1])
    sc = apply_settings(load_scenario("example2"), [("controller.k1", 5.0), ("followers[1].x0", [0.0, 1.0, 2.0])])
    assert sc.controller.k1 == 5.0 and sc.followers[1].x0 == (0.0, 1.0, 2.0)
    for bad, word in (
        ("controller.k1", "PATH=VALUE"),
        ("controller..k1=1", "field path"),
        ("network.delay=0.1:0.2:0", "COUNT"),
        ("network.delay=a:b:3", "numbers"),
    ):
        with pytest.raises(ConfigError, match=word):
            parse_axis(bad)
    with pytest.raises(ConfigError, match=r"controller\.kk1"):
        apply_settings(load_scenario("example2"), [("controller.kk1", 1.0)])
    with pytest.raises(ConfigError, match=r"followers has 10 entries, no \[12\]"):
        apply_settings(load_scenario("example2"), [("followers[12].x0", [0.0, 0.0, 0.0])])


def test_bad_sweep_input_exits_2_before_running(tmp_path, capsys):
    rc = main(["sweep", "example2", "--vary", "controller.k9=1,2", "--out", str(tmp_path / "s"), "--quiet"])
    assert rc == 2
    assert "controller.k9" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
