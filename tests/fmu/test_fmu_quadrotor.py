"""Our second plant FMU, the integer-order rigid-body quadrotor (fmu/quadrotor.py): it builds and
validates, hovers and tilts as a rigid body does, and flies Example 2 with what it lacks named
(payload, bias, ...; velocity derived from x)."""

import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.cli import main
from fomuav_link.results import RunResult
from fomuav_link.scenario import apply_overrides, load_scenario


@pytest.fixture(scope="module")
def quadrotor_fmu(fmu_dir):
    out = fmu_dir / "QuadrotorUAVPlant.fmu"
    assert main(["fmu", "build", "--variant", "quadrotor", "--out", str(out)]) == 0
    assert main(["fmu", "validate", str(out)]) == 0  # fmpy: 0 problems
    return out


def test_the_quadrotor_hovers_then_tilts_and_accelerates_as_a_rigid_body(quadrotor_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=3.0)
    m, g = sc.vehicle_of(0).m_u, sc.model.g
    with FMUPlant(quadrotor_fmu, sc, [0], mapping={"vx": "vel_x", "vy": "vel_y", "vz": "vel_z"}) as p:
        out = p.reset()
        x0 = out.x.copy()
        for k in range(100):  # hover: u_c = m g e3 keeps it where it is
            out = p.step(np.array([[0.0, 0.0, m * g]]), k)
        assert np.allclose(out.x, x0, atol=1e-9) and np.allclose(out.u_applied, [[0.0, 0.0, m * g]])
        for k in range(100, 300):  # 1 N north: the thrust axis tilts, then the body accelerates
            out = p.step(np.array([[1.0, 0.0, m * g]]), k)
    assert out.u_applied[0, 0] == pytest.approx(1.0, rel=2e-3)  # rotor lag and attitude loop settled
    a = out.v[0, 0] / 2.0  # mean acceleration over the 2 s, less than 1/m for lag and drag
    assert 0.5 / m < a < 1.0 / m and abs(out.x[0, 1] - x0[0, 1]) < 1e-9


def test_the_quadrotor_flies_example_2_and_the_run_names_what_it_lacks(quadrotor_fmu, tmp_path, capsys):
    """Example 2 on the quadrotor (``fomuav sim``, 2 s; ``fomuav run --plant fmu:...`` takes the
    same plant through the same contract, measured over 60 s in docs/fmu-swap.md)."""
    out = tmp_path / "sim"
    argv = ["sim", "example2", "--plant", f"fmu:{quadrotor_fmu}", "--duration", "2", "--out", str(out)]
    assert main([*argv, "--no-plots", "--no-csv", "--quiet"]) == 0
    assert "a-order velocity" in capsys.readouterr().err
    table = (out / "plant_contract.md").read_text()
    for item in ("a-order velocity", "payload schedule", "bias", "disturbance", "saturation flags"):
        assert f"| {item} |" in table
    res = RunResult.load(out)
    assert res.status.value == "completed" and res.absent == ("saturated",)
    assert np.all(np.isfinite(res.u_applied)) and np.max(res.u_applied[..., 2]) > 10.0  # rotor force, measured
