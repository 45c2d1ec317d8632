"""Closed loop on Example 2 in-process: the simulator with the FMU plant against the Python plant.

The closed loop amplifies last-bit differences (ftag with the NN and sig(e)^rho terms grows a
perturbation roughly 50x per second after ~4 s; see bench/results/fmu.md), and the C plant is not
bit-identical to the Python plant: fomuav_link.fractional computes the SOE decays with numpy's
SIMD exp and the weights with CPython's own gamma, the C code with libm (exp, tgamma), so a few
table entries differ in the last bit. Over the first 4 s the amplification has not started and
the trajectories agree to ~1e-13 m; this test holds that to the 1e-9 m contract.
"""

import numpy as np

from fomuav_link.scenario import apply_overrides, load_scenario
from fomuav_link.sim import simulate
from fmu.plant import FMUPlant


def test_example2_closed_loop_with_boundary_layer_matches(fractional_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=4.0, switching="boundary")
    assert sc.controller.switching == "boundary"
    ref = simulate(sc)
    with FMUPlant(fractional_fmu, sc) as plant:
        got = simulate(sc, plant=plant)
    assert ref.status == got.status and got.steps == sc.clock.steps
    dx = float(np.max(np.abs(ref.x - got.x)))
    print(f"closed loop 4 s, boundary layer: max |x_py - x_fmu| = {dx:.3e} m")
    assert dx <= 1e-9
    assert np.array_equal(ref.m_true, got.m_true)
    assert np.max(np.abs(got.x[-1] - got.x[0])) > 0.1  # the swarm moved: not a trivial run
