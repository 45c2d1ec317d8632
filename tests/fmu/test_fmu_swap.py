"""Another plant FMU (other port names, a = 1, no alpha parameter) under a mapping, and the
independent master libcosim running the FMU with the same trajectory."""

import dataclasses
import shutil

import numpy as np
import pytest
from fomuav_link.fmu.mapping import render_mapping, variant_mapping
from fomuav_link.fmu.plant import FMUPlant, sidecar_mapping_path, vehicle_params

from fomuav_link.errors import FMUVariableError
from fomuav_link.model.plant import FractionalPlant, PlantParams
from fomuav_link.scenario import apply_overrides, load_scenario


def _hover_inputs(steps, n, seed=5):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-2.0, 2.0, size=(steps, n, 3))
    u[..., 2] += 2.0 * 9.81 / 0.75
    return u


def test_integer_order_fmu_under_a_mapping_matches_the_python_trapezoid(integer_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=5.0)
    ids = [1, 4]
    params = dataclasses.replace(PlantParams.from_scenario(sc, ids), alpha=1.0)  # the same vehicles, a = 1
    py = FractionalPlant(
        params,
        sc.clock.dt,
        sc.clock.plant_substeps,
        memory="soe",
        tol=sc.numerics.soe_tol,
        horizon=sc.numerics.horizon(sc.clock),
    )
    u = _hover_inputs(sc.clock.steps, len(ids))
    with FMUPlant(integer_fmu, sc, ids, mapping=variant_mapping("integer")) as fp:
        a, b = py.reset(), fp.reset()
        for k in range(sc.clock.steps):
            a, b = py.step(u[k], k), fp.step(u[k], k)
            assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
            assert np.array_equal(a.u_applied, b.u_applied) and np.array_equal(a.m_true, b.m_true)
    assert np.max(np.abs(b.x - py.params.x0)) > 0.1  # the vehicles moved


def test_unmapped_or_mistyped_variables_name_what_the_fmu_offers(integer_fmu, tmp_path):
    sc = apply_overrides(load_scenario("example2"), duration=1.0)
    alone = tmp_path / "alone.fmu"  # a copy without the sidecar mapping
    shutil.copy(integer_fmu, alone)
    with FMUPlant(alone, sc, [0]) as fp:
        with pytest.raises(FMUVariableError) as err:
            fp.reset()
    text = str(err.value)
    assert "'u_c_x' -> 'u_c_x': no such variable" in text
    assert "'alpha'" not in text.split("The FMU offers")[0]  # parameters are optional (minimal contract)
    assert "F_north (input Real)" in text  # what the FMU offers
    bad = dict(variant_mapping("integer"), x="clip_north")
    with FMUPlant(alone, sc, [0], mapping=bad) as fp:
        with pytest.raises(FMUVariableError, match="'x' -> 'clip_north': has type Boolean, expected Real"):
            fp.reset()


def test_sidecar_mapping_file_is_used_by_default(integer_fmu, tmp_path):
    sc = apply_overrides(load_scenario("example2"), duration=0.5)
    path = tmp_path / "Other.fmu"
    shutil.copy(integer_fmu, path)
    sidecar_mapping_path(path).write_text(render_mapping(variant_mapping("integer")))
    with FMUPlant(path, sc, [0]) as fp:  # mapping=None: reads Other.map.toml
        out = fp.reset()
        out = fp.step(np.array([[0.0, 0.0, 30.0]]), 0)
    assert out.x[0, 2] > sc.follower(0).x0[2]


def test_libcosim_runs_the_fmu_with_the_same_trajectory(fractional_fmu):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)

    sc = apply_overrides(load_scenario("example2"), duration=3.0)
    vid, steps, dt = 3, 300, sc.clock.dt
    u_c = np.array([0.8, -0.6, 26.0])
    params = vehicle_params(sc, vid)
    # reference: FMUPlant through fmpy with the same constant input
    with FMUPlant(fractional_fmu, sc, [vid]) as fp:
        fp.reset()
        ref = np.array([np.concatenate([o.x[0], o.v[0]]) for o in (fp.step(u_c[None], k) for k in range(steps))])
    import fmpy

    md = fmpy.read_model_description(str(fractional_fmu))
    vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
    execution = CosimExecution.from_step_size(step_size=int(round(dt * 1e9)))
    slave = CosimLocalSlave(fmu_path=str(fractional_fmu), instance_name="uav")
    index = execution.add_local_slave(local_slave=slave)
    setters = {
        "Real": execution.real_initial_value,
        "Integer": execution.integer_initial_value,
        "Boolean": execution.boolean_initial_value,
    }
    for name, value in params.items():
        ref_, type_ = vr[name]
        assert setters[type_](index, ref_, value)
    for name, value in zip(("u_c_x", "u_c_y", "u_c_z"), u_c):
        assert execution.real_initial_value(index, vr[name][0], float(value))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer=observer)
    outs = ("x", "y", "z", "vx", "vy", "vz")
    for name in outs:
        assert observer.start_time_series(index, value_reference=vr[name][0], variable_type=CosimVariableType.REAL)
    assert execution.simulate_until(target_time=int(round(steps * dt * 1e9)))
    cols = []
    for name in outs:
        samples = observer.time_series_real_samples(index, vr[name][0], from_step=1, sample_count=steps)
        _times, step_numbers, values = samples
        assert list(step_numbers) == list(range(1, steps + 1))
        cols.append(np.array(values))
    got = np.stack(cols, axis=1)
    assert got.shape == ref.shape
    assert np.array_equal(got, ref)
