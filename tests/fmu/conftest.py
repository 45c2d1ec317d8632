"""Fixtures of the FMU tests: the two FMUs, built once per session from the sources into a temp dir."""

import subprocess
import sys
from pathlib import Path

import pytest
from fomuav_link.fmu.build import build_fmu


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def fractional_fmu(fmu_dir):
    """FractionalUAVPlant.fmu built from fmu/sources (no committed binary)."""
    return build_fmu(fmu_dir / "FractionalUAVPlant.fmu", "fractional")


@pytest.fixture(scope="session")
def integer_fmu(fmu_dir):
    """IntegerUAVPlant.fmu: the same sources, a = 1, other port names, no alpha parameter."""
    return build_fmu(fmu_dir / "IntegerUAVPlant.fmu", "integer")


FOREIGN = Path(__file__).parent / "foreign"


def pythonfmu_build(script: Path, out_dir: Path) -> Path:
    """``pythonfmu build -f SCRIPT -d OUT_DIR`` (the pythonfmu CLI of the test extra); the .fmu path."""
    proc = subprocess.run(
        [str(Path(sys.executable).with_name("pythonfmu")), "build", "-f", str(script), "-d", str(out_dir)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out_dir / f"{script.stem}.fmu"


@pytest.fixture(scope="session")
def pythonfmu_builder():
    """:func:`pythonfmu_build` for test modules (a fixture: ``conftest`` is not importable by name)."""
    return pythonfmu_build


@pytest.fixture(scope="session")
def double_integrator_fmu(fmu_dir):
    """A third-party FMU (pythonfmu) with exactly the README's ports and none of our parameters."""
    return pythonfmu_build(FOREIGN / "DoubleIntegrator.py", fmu_dir)


@pytest.fixture(scope="session")
def ned_fmu(fmu_dir):
    """NedUAVPlant.fmu: our plant with NED ports under other names (F_down, pos_down ...), no sidecar."""
    return build_fmu(fmu_dir / "NedUAVPlant.fmu", "ned")
