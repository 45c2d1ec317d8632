"""The laws in closed loop on the article's examples: ftag against baseline, the derived signs
against their opposites, saturation bounds, containment, and what `published` does."""

import dataclasses
import math

import numpy as np
import pytest

from fomuav_link.control import FTAG
from fomuav_link.metrics import compute_metrics
from fomuav_link.results import RunStatus

replace_variant = dataclasses.replace

EXAMPLES = ["example1", "example2"]


def _worse(a: float, b: float) -> bool:
    """b is worse than a (NaN, i.e. never converged, is the worst)."""
    return (math.isnan(b) and not math.isnan(a)) or (not math.isnan(a) and not math.isnan(b) and b > a)


@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.slow
def test_ftag_beats_baseline(runs, name):
    f, b = compute_metrics(runs(name, "ftag")), compute_metrics(runs(name, "baseline"))
    assert f.status == b.status == "completed"
    assert f.rms_error < b.rms_error
    assert f.rms_error_steady < b.rms_error_steady
    assert _worse(f.max_error_after_convergence, b.max_error_after_convergence)
    assert _worse(f.convergence_time, b.convergence_time)
    assert f.hull_distance_steady < b.hull_distance_steady
    assert f.payload_error_m_over_g3_steady < b.payload_error_m_over_g3_steady


@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.slow
def test_ftag_keeps_every_applied_input_within_its_bounds(runs, name):
    r = runs(name, "ftag")
    sat = r.scenario.vehicle.saturation
    lo, hi = np.array(sat.lower), np.array(sat.upper)
    assert r.steps == r.scenario.clock.steps
    assert np.all(r.u_applied >= lo) and np.all(r.u_applied <= hi)
    # the bound is active (the initial transient needs more than 5 N), so the check is not vacuous
    assert np.any(r.saturated[..., :2])
    assert np.max(np.abs(r.u_c[..., :2])) > hi[0]


@pytest.mark.parametrize("name, hull_bound", [("example1", 0.1), ("example2", 0.25)])
def test_ftag_contains_the_followers(runs, name, hull_bound):
    """e converges to a few cm; the distance to the current hull is limited by the 80 ms delay in
    Example 2 (the followers track the delayed rotating segment: ~0.19 m, measured to scale
    linearly with the delay), within 0.1 m in Example 1."""
    r = runs(name, "ftag")
    m = compute_metrics(r)
    assert m.max_error_steady < 0.05
    assert m.hull_distance_steady < hull_bound
    assert m.hull_distance_final < hull_bound
    # containment, not a collapse onto one leader: followers spread over the hull
    assert np.ptp(r.x[-1, :, 0]) > 1.0 or np.ptp(r.x[-1, :, 1]) > 1.0


@pytest.mark.slow
def test_mass_law_sign_the_derived_one_does_better(variant_runs):
    right = compute_metrics(variant_runs("example2", replace_variant(FTAG, use_nn=False), 15.0))
    wrong = compute_metrics(variant_runs("example2", replace_variant(FTAG, use_nn=False, mass_sign=+1.0), 15.0))
    assert right.rms_error_steady < 0.2 * wrong.rms_error_steady
    assert right.payload_error_m_over_g3_steady < 0.5 * wrong.payload_error_m_over_g3_steady


@pytest.mark.slow
def test_nn_law_sign_the_derived_one_does_better(variant_runs):
    # mass fixed (as baseline), only the NN compensates the unknown weight
    right = compute_metrics(variant_runs("example2", replace_variant(FTAG, adapt_mass=False), 15.0))
    wrong = compute_metrics(variant_runs("example2", replace_variant(FTAG, adapt_mass=False, nn_sign=-1.0), 15.0))
    assert right.rms_error_steady < 0.2 * wrong.rms_error_steady
    assert right.hull_distance_steady < 0.2 * wrong.hull_distance_steady


def test_published_runs_to_a_status_and_leaves_the_hull(runs):
    r = runs("example2", "published", 10.0)
    assert r.status in (RunStatus.COMPLETED, RunStatus.DIVERGED)
    m = compute_metrics(r)
    # what it does (recorded in the report): followers leave the hull, the mass estimate runs off
    print(
        f"published, example2, 10 s: {m.status}, steady hull distance {m.hull_distance_steady:.3g} m, "
        f"m_hat at the end {float(np.mean(r.m_hat[-1])):.3g} kg"
    )
    assert m.hull_distance_steady > 1.0


@pytest.mark.slow
def test_example2_hull_distance_is_the_delay_lag(make_scenario):
    """With one control step of delay instead of 80 ms, Example 2's followers sit within 0.1 m of
    the current hull: the 0.19 m at 80 ms is the lag behind the rotating segment, not a bias."""
    from fomuav_link.sim import simulate

    m = compute_metrics(simulate(make_scenario("example2", "ftag", 20.0, delay=0.01)))
    assert m.hull_distance_steady < 0.1
