"""Shared runs of the simulator, computed once per session (they are the expensive part)."""

import functools

import pytest

from fomuav_link.control import make_controller
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.sim import simulate

# Long enough to mean something (transient, payload change, steady window), cheap enough for CI:
# dt = 0.01 s with one plant step per control step.
COMPARE_DURATION = 25.0


def scenario_for(name: str, kind: str = "ftag", duration: float = COMPARE_DURATION, substeps: int = 1, **overrides):
    d = scenario_to_dict(apply_overrides(load_scenario(name), controller=kind, duration=duration, **overrides))
    d["clock"]["plant_substeps"] = substeps
    return parse_scenario(d)


def controller_for(sc, variant):
    """The law of ``variant`` with the scenario's gains, for all its followers."""
    return make_controller(sc, len(sc.followers), variant)


@functools.cache
def cached_run(name: str, kind: str, duration: float = COMPARE_DURATION):
    return simulate(scenario_for(name, kind, duration))


@functools.cache
def cached_variant_run(name: str, variant, duration: float):
    sc = scenario_for(name, "ftag", duration)
    return simulate(sc, controller=controller_for(sc, variant))


@pytest.fixture(scope="session")
def runs():
    """``runs(name, kind)`` -> RunResult of the comparison runs (cached)."""
    return cached_run


@pytest.fixture(scope="session")
def variant_runs():
    """``variant_runs(name, variant, duration)`` -> RunResult with a custom LawVariant (cached)."""
    return cached_variant_run


@pytest.fixture(scope="session")
def make_scenario():
    """``make_scenario(name, kind, duration, substeps=1, **overrides)`` -> Scenario."""
    return scenario_for
