"""Bad plant FMUs through ``fomuav sim`` (and ``fomuav run`` for one): files that cannot serve are
refused with exit 2 and a message naming what is wrong; FMUs that fail while stepping end the run
(exit 1, run directory written) with the FMU's own log message and the step it happened at.
Every command runs with a timeout: none hangs."""

import re
import subprocess
import sys
import zipfile
from dataclasses import dataclass

import pytest

from fomuav_link.cli import main
from fomuav_link.results import RunResult

# a third-party plant that goes wrong at t >= 0.1 s in one of several ways (pythonfmu)
FAULTY = """
import math
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class {name}(Fmi2Slave):
    description = "a plant FMU that fails at t >= 0.1 s: {mode}"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for ax in "xyz":
            setattr(self, f"u_c_{{ax}}", 0.0)
            setattr(self, ax, 0.0)
            self.register_variable(Real(f"u_c_{{ax}}", causality=Fmi2Causality.input))
        for ax in "xyz":
            self.register_variable(Real(ax, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time >= 0.1 - 1e-9:
            mode = "{mode}"
            if mode == "raise":
                raise RuntimeError("rotor table index out of range")
            if mode == "nan":
                self.x = math.nan
                return True
            if mode == "refuse":
                return False
        self.z += step_size * self.u_c_z * 1e-3
        return True
"""


@dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def sim(capsys):
    """``fomuav sim`` in this process (the bad FMUs fail within 0.1 s of simulated time)."""

    def run(fmu, out, *extra):
        argv = ["sim", "example2", "--plant", f"fmu:{fmu}", "--duration", "1", "--no-plots", "--no-csv"]
        rc = main([*argv, "--quiet", "--out", str(out), *extra])
        got = capsys.readouterr()
        return Outcome(rc, got.out, got.err)

    return run


def _sim_process(fmu, out):
    """``fomuav sim`` as its own process (a pythonfmu FMU failing inside pytest's process can take
    it down), with a timeout: never a hang."""
    cmd = [sys.executable, "-m", "fomuav_link", "sim", "example2", "--plant", f"fmu:{fmu}", "--duration", "1"]
    cmd += ["--no-plots", "--no-csv", "--quiet", "--out", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _rezip(src, dst, edit):
    """A copy of ``src`` with ``edit(name, bytes) -> (name, bytes) | None`` applied to each member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            got = edit(item.filename, zin.read(item.filename))
            if got is not None:
                zout.writestr(got[0], got[1])
    return dst


def _xml(edit):
    return lambda name, data: (name, edit(data.decode()).encode()) if name == "modelDescription.xml" else (name, data)


@pytest.fixture(scope="module")
def faulty(pythonfmu_builder, tmp_path_factory):
    d = tmp_path_factory.mktemp("faulty")
    out = {}
    for mode in ("raise", "nan", "refuse"):
        script = d / f"Faulty{mode.capitalize()}.py"
        script.write_text(FAULTY.format(name=script.stem, mode=mode))
        out[mode] = pythonfmu_builder(script, d)
    return out


def _refused(proc, *needles):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    for needle in needles:
        assert re.search(needle, proc.stderr), (needle, proc.stderr)


def test_not_a_zip(tmp_path, sim):
    fmu = tmp_path / "plant.fmu"
    fmu.write_text("this is not an FMU")
    _refused(sim(fmu, tmp_path / "o"), r"plant\.fmu is not an FMU: not a zip archive")
    assert not (tmp_path / "o").exists()


def test_no_model_description(double_integrator_fmu, tmp_path, sim):
    fmu = _rezip(
        double_integrator_fmu, tmp_path / "nomd.fmu", lambda n, b: None if n == "modelDescription.xml" else (n, b)
    )
    _refused(sim(fmu, tmp_path / "o"), r"not an FMU: no modelDescription\.xml")


def test_broken_model_description(double_integrator_fmu, tmp_path, sim):
    fmu = _rezip(double_integrator_fmu, tmp_path / "broken.fmu", _xml(lambda x: x[: len(x) // 2]))
    _refused(sim(fmu, tmp_path / "o"), r"cannot read modelDescription\.xml")


def test_model_exchange_only(double_integrator_fmu, tmp_path, sim):
    me = _xml(lambda x: re.sub(r"<CoSimulation [^>]*/>", '<ModelExchange modelIdentifier="DoubleIntegrator"/>', x))
    fmu = _rezip(double_integrator_fmu, tmp_path / "me.fmu", me)
    _refused(sim(fmu, tmp_path / "o"), r"not a co-simulation FMU \(it offers only modelExchange\)")


def test_wrong_fmi_version(double_integrator_fmu, tmp_path, sim):
    fmu = _rezip(
        double_integrator_fmu, tmp_path / "v1.fmu", _xml(lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    )
    _refused(sim(fmu, tmp_path / "o"), r"FMI version '?1\.0'? is not supported|cannot read modelDescription")


def test_no_binary_for_this_platform(double_integrator_fmu, tmp_path, sim):
    fmu = _rezip(
        double_integrator_fmu, tmp_path / "win.fmu", lambda n, b: None if n.startswith("binaries/linux64") else (n, b)
    )
    _refused(
        sim(fmu, tmp_path / "o"),
        r"no binary for this platform \(need binaries/linux64/DoubleIntegrator\.so; the FMU has win64\)",
    )


def _failed_run(proc, out, status, *needles):
    assert proc.returncode == 1, proc.stdout + proc.stderr
    for needle in needles:
        assert re.search(needle, proc.stdout), (needle, proc.stdout)
    res = RunResult.load(out)  # the run directory is written, cut at the failing step
    assert res.status.value == status and res.steps == 10
    return res


def test_exception_in_do_step_ends_the_run_with_the_fmus_message(faulty, tmp_path):
    proc = _sim_process(faulty["raise"], tmp_path / "o")
    _failed_run(
        proc,
        tmp_path / "o",
        "failed",
        r"failed after 0\.10 s",
        r"doStep at step 10 \(t = 0\.1 s",
        r"FMU log: .*RuntimeError\('rotor table index out of range'\)",
    )


def test_nan_outputs_end_the_run_at_that_step(faulty, tmp_path):
    proc = _sim_process(faulty["nan"], tmp_path / "o")
    _failed_run(proc, tmp_path / "o", "diverged", r"the FMU returned a non-finite state at step 11 \(t = 0\.11 s\)")


def test_do_step_refusing_ends_the_run_with_its_status(faulty, tmp_path):
    proc = _sim_process(faulty["refuse"], tmp_path / "o")
    _failed_run(proc, tmp_path / "o", "failed", r"doStep at step 10 .* failed .*status \d \((discard|error|fatal)\)")


def test_a_lost_vehicle_process_is_reported_with_what_it_said(tmp_path):
    """``fomuav run``: the vehicle process's ``failed:`` line (the FMU's message and step, as
    test_exception_in_do_step... prints it) is the cause the run's loss message quotes."""
    from fomuav_link.launch.launcher import log_cause, log_tail

    log = tmp_path / "vehicles.log"
    log.write_text(
        "fomuav sitl: vehicles [0] on udp ...\n"
        "fomuav sitl: failed: at step 10: doStep at step 10 ... FMU log: RuntimeError('rotor')\n"
        "fomuav sitl: stopped after 10 steps; logs in x\n"
    )
    assert log_cause(log_tail(log)).startswith("fomuav sitl: failed: at step 10: doStep at step 10")
