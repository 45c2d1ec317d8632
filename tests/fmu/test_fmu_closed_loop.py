"""Closed loop on Example 2 in-process: the simulator with the FMU plant against the Python plant.

The closed loop amplifies last-bit differences (ftag's sig(e)^rho term is non-Lipschitz at 0: a
perturbation of a few ulps grows roughly 50x per second after ~4 s, see bench/results/fmu.md), so
agreement over 20 s needs bit-identical plants. Both plants compute the same formulas in the same
order with the same libm (Gamma included: fomuav_link/fractional/_libm.py), so the whole closed
loop is bit-identical; the test holds the SPEC's 1e-9 m contract and the bit-identity itself.
The 60 s runs, sign and boundary switching, are in bench/fmu.py --agreement.
"""

import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.scenario import apply_overrides, load_scenario
from fomuav_link.sim import simulate


@pytest.mark.slow
def test_example2_closed_loop_20s_with_boundary_layer_is_bit_identical(fractional_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=20.0, switching="boundary")
    assert sc.controller.switching == "boundary"
    assert sc.clock.dt == 0.01 and sc.clock.plant_substeps == 10 and sc.clock.steps == 2000
    ref = simulate(sc)
    with FMUPlant(fractional_fmu, sc) as plant:
        got = simulate(sc, plant=plant)
    assert ref.status == got.status and got.steps == sc.clock.steps
    dx = float(np.max(np.abs(ref.x - got.x)))
    print(f"closed loop 20 s, boundary layer: max |x_py - x_fmu| = {dx:.3e} m")
    assert dx <= 1e-9
    assert np.array_equal(ref.x, got.x) and np.array_equal(ref.v, got.v)
    assert np.array_equal(ref.m_true, got.m_true)
    assert np.max(np.abs(got.x[-1] - got.x[0])) > 0.1  # the swarm moved: not a trivial run


@pytest.mark.parametrize(
    "alpha, memory, duration",
    [(0.3, "soe", 3.0), (0.5, "soe", 3.0), (0.7, "soe", 3.0), (0.5, "full", 0.5), (1.0, "soe", 3.0)],
)
def test_example2_closed_loop_at_other_orders_is_bit_identical(fractional_fmu, alpha, memory, duration):
    """Other orders (and full memory) through the same closed loop: the FMU's C and the Python
    plant (the same C kernel, fractional/csrc) agree to the bit, as at alpha = 0.9; at 1 the
    integer order (trapezoid)."""
    from fomuav_link.launch.swarm import with_fields

    sc = with_fields(
        apply_overrides(load_scenario("example2"), duration=duration, switching="boundary", memory=memory),
        model={"alpha": alpha},
    )
    assert sc.numerics.memory == memory and sc.model.alpha == alpha
    ref = simulate(sc)
    with FMUPlant(fractional_fmu, sc) as plant:
        got = simulate(sc, plant=plant)
    assert ref.status == got.status and got.steps == sc.clock.steps
    assert np.array_equal(ref.x, got.x) and np.array_equal(ref.v, got.v)
    assert ref.status.value == "completed" and np.max(np.abs(got.x[-1] - got.x[0])) > 0.5  # a real flight
