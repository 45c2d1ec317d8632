"""``fomuav fmu ssp``: the plants of Example 2 as an SSP 1.0 package that other masters open.
libcosim (libcosimpy) loads it, sets constant inputs and steps every plant bit-identically to
FMUPlant; fmpy reads it and validates the SSD against the SSP 1.0 schema."""

import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant, vehicle_params

from fomuav_link.cli import main
from fomuav_link.scenario import load_scenario

STEPS = 100


@pytest.fixture(scope="module")
def example2_ssp(fractional_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "system.ssp"
    assert main(["fmu", "ssp", "example2", "--fmu", str(fractional_fmu), "--out", str(out)]) == 0
    return out


def _reference(fmu, u_c):
    """FMUPlant (fmpy) states x, y, z, vx, vy, vz after each of STEPS steps, (STEPS, n, 6)."""
    sc = load_scenario("example2")
    with FMUPlant(fmu, sc) as p:
        p.reset()
        outs = [p.step(u_c, k) for k in range(STEPS)]
    return np.array([np.concatenate([o.x, o.v], axis=1) for o in outs]), sc


def test_libcosim_loads_and_steps_every_plant_bit_identically(example2_ssp, fractional_fmu):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    sc = load_scenario("example2")
    n = len(sc.followers)
    rng = np.random.default_rng(3)
    u_c = rng.uniform(-2.0, 2.0, (n, 3)) + [0.0, 0.0, 24.0]  # constant per vehicle
    ref, sc = _reference(fractional_fmu, u_c)
    ex = CosimExecution.from_ssp_file(str(example2_ssp))  # step size from the package (dt)
    assert ex.num_slaves() == n
    import fmpy

    vr = {v.name: v.valueReference for v in fmpy.read_model_description(str(fractional_fmu)).modelVariables}
    obs = CosimObserver.create_time_series()
    ex.add_observer(observer=obs)
    idx = {}
    for row, vid in enumerate(sc.follower_ids):
        i = idx[vid] = ex.slave_index_from_instance_name(f"uav{vid}")
        for ax, value in zip("xyz", u_c[row]):
            assert ex.real_initial_value(i, vr[f"u_c_{ax}"], float(value))
        for name in ("x", "y", "z", "vx", "vy", "vz"):
            assert obs.start_time_series(i, value_reference=vr[name], variable_type=CosimVariableType.REAL)
    assert ex.simulate_until(target_time=int(round(STEPS * sc.clock.dt * 1e9)))
    got = np.empty_like(ref)
    for row, vid in enumerate(sc.follower_ids):
        for col, name in enumerate(("x", "y", "z", "vx", "vy", "vz")):
            _t, steps, values = obs.time_series_real_samples(idx[vid], vr[name], from_step=1, sample_count=STEPS)
            assert list(steps) == list(range(1, STEPS + 1))
            got[:, row, col] = values
    assert np.array_equal(got, ref)  # the parameters of every vehicle came from the package
    assert np.ptp(got[:, :, 2]) > 0.01


def test_fmpy_reads_and_validates_the_ssd(example2_ssp):
    """fmpy 0.3.32's simulate_ssp cannot step a system with unconnected inputs (fmu/ssp.py):
    its reader, with the SSP 1.0 schema, is where its SSP support suffices."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(example2_ssp), validate=True)  # raises on a schema violation
    comps = ssd.system.elements
    sc = load_scenario("example2")
    assert [c.name for c in comps] == [f"uav{i}" for i in sc.follower_ids]
    assert {c.name for c in comps[0].connectors} >= {"u_c_x", "u_c_z", "x", "z", "vz", "m_true", "saturated_z"}
    values = {p.name: p.value for b in comps[3].parameterBindings for s in b.parameterValues for p in s.parameters}
    want = vehicle_params(sc, sc.follower_ids[3])
    assert set(values) == set(want)
    assert float(values["x0_x"]) == want["x0_x"] and float(values["payload_mass_2"]) == want["payload_mass_2"]
