"""Fixtures of the FMU tests: the two FMUs, built once per session from the sources into a temp dir."""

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
