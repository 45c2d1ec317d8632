"""The minimal plant-FMU contract with a third-party FMU (a pythonfmu double integrator with only
the README's ports): it runs in ``fomuav sim`` and ``fomuav run`` with no mapping file, what it
lacks is named in a table (console, plant_contract.md, report.md), the signals it does not give
are absent (NaN + RunResult.absent) and their metrics "not measured"; ``--strict`` refuses it."""

import json
import subprocess
import sys

import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.cli import main
from fomuav_link.errors import BadFMUError, ConfigError, FMUVariableError
from fomuav_link.fractional import CaputoDerivative
from fomuav_link.results import RunResult
from fomuav_link.scenario import apply_overrides, load_scenario

APPLIED = ("chattering_applied", "sign_changes_per_s_steady")  # the metrics of the applied force
NAMED = ("payload schedule", "bias", "disturbance", "saturation", "applied force")


def _check_run_directory(out):
    table = (out / "plant_contract.md").read_text()
    for item in NAMED:
        assert f"| {item} |" in table, item
    report = (out / "report.md").read_text()
    assert "## Plant FMU contract" in report and "| payload schedule |" in report
    for name in APPLIED:
        assert f"| `{name}` | not measured: the plant gives no `u_applied`" in report
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(APPLIED) <= set(metrics["not_measured"]) and metrics["chattering_applied"] is None
    res = RunResult.load(out)
    assert res.absent == ("u_applied", "saturated")
    assert np.all(np.isnan(res.u_applied)) and not np.any(res.saturated)  # never fabricated
    assert np.all(res.m_true[1:] == 2.0)  # the FMU's own mass output, not the scenario's payload
    return res


@pytest.mark.slow
def test_sim_runs_the_foreign_fmu_and_names_what_it_lacks(double_integrator_fmu, tmp_path, capsys):
    out = tmp_path / "sim"
    args = ["sim", "example2", "--plant", f"fmu:{double_integrator_fmu}", "--duration", "0.5", "--out", str(out)]
    assert main([*args, "--quiet", "--no-csv"]) == 0
    err = capsys.readouterr().err
    assert err.count("lacks") == 1 and "payload schedule" in err  # once, at start
    res = _check_run_directory(out)
    assert np.ptp(res.x[:, :, 2]) > 0.01  # the point mass moved under the controller's force
    assert (out / "control_inputs.png").is_file() or list(out.glob("*.png"))  # plots survive NaN


def test_strict_refuses_the_foreign_fmu_with_exit_2_in_sim_run_and_sitl(double_integrator_fmu, tmp_path, capsys):
    for cmd in ("sim", "run"):
        out = tmp_path / cmd
        argv = [cmd, "example2", "--plant", f"fmu:{double_integrator_fmu}", "--strict", "--out", str(out)]
        assert main([*argv, "--duration", "1", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "--strict" in err and "payload schedule" in err and "applied force" in err
        assert not (out / "vehicles").exists()  # refused before any process started
    logs = tmp_path / "sitl"
    assert (
        main(["sitl", "--id", "0", "--plant", f"fmu:{double_integrator_fmu}", "--strict", "--log-dir", str(logs)]) == 2
    )
    assert "payload schedule" in capsys.readouterr().err and not logs.exists()  # before any bind


def test_our_fmu_fulfils_the_whole_contract(fractional_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=0.2)
    plant = FMUPlant(fractional_fmu, sc, [0], strict=True)
    assert plant.contract.rows == [] and plant.absent == ()
    plant.contract.check_strict()  # no error


def test_missing_velocity_is_derived_by_the_caputo_derivative(double_integrator_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=0.5)
    mapping = {"vx": "", "vy": "", "vz": ""}
    num = sc.numerics  # the leaders' derivative of the same scenario (sim.make_leaders)
    deriv = CaputoDerivative(
        sc.model.alpha, sc.clock.dt, (2, 3), memory=num.memory, tol=num.soe_tol, horizon=num.horizon(sc.clock)
    )
    with FMUPlant(double_integrator_fmu, sc, [0, 5], mapping=mapping) as fp:
        assert fp.contract.derived_velocity and "a-order velocity" in fp.contract.text()
        out = fp.reset()
        assert np.array_equal(out.v, deriv.push(out.x))
        for k in range(40):
            out = fp.step(np.tile([1.0, -0.5, 25.0], (2, 1)), k)
            assert np.array_equal(out.v, deriv.push(out.x))
    assert np.all(np.abs(out.v[:, 2]) > 0.1)


def test_required_ports_and_bad_mappings_are_bad_input(double_integrator_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=0.5)
    with pytest.raises(ConfigError, match="z is a required port"):
        FMUPlant(double_integrator_fmu, sc, [0], mapping={"z": ""})
    with pytest.raises(FMUVariableError, match="'m_u' -> 'no_such': no such variable") as err:
        _ = FMUPlant(double_integrator_fmu, sc, [0], mapping={"m_u": "no_such"}).contract
    assert isinstance(err.value, BadFMUError) and isinstance(err.value, ConfigError)  # exit 2
    with pytest.raises(FMUVariableError, match="'x' -> 'mass': has causality parameter"):
        _ = FMUPlant(double_integrator_fmu, sc, [0], mapping={"x": "mass"}).contract


@pytest.mark.slow
def test_run_drives_the_foreign_fmu_bit_identical_to_sim(double_integrator_fmu, tmp_path):
    from _ports import free_port_block

    sim_out, run_out = tmp_path / "sim", tmp_path / "run"
    plant = f"fmu:{double_integrator_fmu}"
    common = ["example2", "--plant", plant, "--duration", "1", "--no-plots", "--quiet"]
    assert main(["sim", *common, "--wire", "mavlink", "--out", str(sim_out)]) == 0
    base = free_port_block(24)
    proc = subprocess.run(
        [sys.executable, "-m", "fomuav_link", "run", *common, "--out", str(run_out)]
        + ["--sitl-port", str(base), "--zenoh-port", str(base + 12)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (
        proc.stderr.count("lacks 13 feature(s)") == 1
        and "sign changes/s of u_xy in steady state not measured" in proc.stdout
    )
    res = _check_run_directory(run_out)
    ref = RunResult.load(sim_out)
    assert np.array_equal(res.x, ref.x)  # the distributed run computes what the simulator does
