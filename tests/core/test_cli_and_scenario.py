"""The CLI entry points and the scenario schema: loading, validation messages, round trips."""

import subprocess
import sys
from pathlib import Path

import pytest

import fomuav_link
from fomuav_link.errors import ScenarioError
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict


def test_version_from_console_script_and_module():
    script = str(Path(sys.executable).parent / "fomuav")
    for cmd in ([script, "--version"], [sys.executable, "-m", "fomuav_link", "--version"]):
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        assert fomuav_link.__version__ in out.stdout


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_builtin_scenarios_round_trip(name):
    sc = load_scenario(name)
    assert parse_scenario(scenario_to_dict(sc)) == sc
    assert sc.clock.steps * sc.clock.dt == pytest.approx(sc.clock.duration)


def test_example2_carries_the_article_values():
    sc = load_scenario("example2")
    assert (len(sc.followers), len(sc.leaders)) == (10, 2)
    v = sc.vehicle_of(3)
    assert v.effectiveness == (0.7, 0.8, 0.75)
    assert [(bp.t, bp.mass) for bp in v.payload] == [(0.0, 0.3), (10.0, 0.8)]
    assert sc.follower(0).x0 == (-5.5, 2.7, 1.0)
    assert sc.network.delay == 0.08 and sc.controller.m_hat0 == 1.7
    # the vertical bound must let the heaviest vehicle hover (SPEC 3.4)
    assert v.saturation.upper[2] > v.max_mass * sc.model.g


def _base():
    return scenario_to_dict(load_scenario("example2"))


@pytest.mark.parametrize(
    "mutate, path, words",
    [
        (lambda d: d["controller"].update(kind="pid"), "controller.kind", "must be one of"),
        (lambda d: d["clock"].update(dt="fast"), "clock.dt", "must be a number"),
        (lambda d: d["clock"].update(warp=2), "clock.warp", "unknown field"),
        (lambda d: d["followers"][3].update(x0=[1.0, 2.0]), "followers[3].x0", "3 entries"),
        (lambda d: d["followers"][2].pop("x0"), "followers[2].x0", "missing required field"),
        (lambda d: d["model"].update(alpha=1.2), "model.alpha", "(0, 1]"),
        (lambda d: d["network"]["links"][0].update(receiver=11), "network.links[0].receiver", "follower"),
        (
            lambda d: d["followers"][1]["vehicle"].update(effectiveness=[0.7, 0.0, 1.0]),
            "followers[1].vehicle.effectiveness",
            "(0, 1]",
        ),
        (lambda d: d["clock"].update(duration=0.015), "clock.duration", "whole number"),
    ],
)
def test_bad_fields_are_named(mutate, path, words):
    d = _base()
    mutate(d)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(d)
    assert info.value.path == path
    assert words in str(info.value)


def test_overrides_apply_after_the_file():
    sc = apply_overrides(load_scenario("example1"), controller="baseline", duration=5.0, delay=0.2)
    assert sc.controller.kind == "baseline" and sc.clock.duration == 5.0
    assert all(sc.network.link_delay(link) == 0.2 for link in sc.network.links)


def test_bad_toml_file_gives_a_clear_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.toml")
