"""Build, package, validation, the variable table and the command line of the plant FMU."""

import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu
from fomuav_link.fmu.build import SOURCES_DIR, build_fmu, cached_fmu, find_compiler, source_files
from fomuav_link.fmu.variables import VARIABLES, VARIANTS, render_header

from fomuav_link import cli
from fomuav_link.errors import FMUError

REPO = Path(__file__).resolve().parents[2]


def test_committed_header_is_generated_from_the_table():
    assert (SOURCES_DIR / "variables.h").read_text() == render_header()


@pytest.mark.parametrize("variant", ["fractional", "integer"])
def test_fmpy_validation_reports_no_problems(request, variant):
    path = request.getfixturevalue(f"{variant}_fmu")
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path), validate=True)
    cs = md.coSimulation
    assert cs.modelIdentifier == VARIANTS[variant].model_identifier
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canHandleVariableCommunicationStepSize
    units = {u.name for u in md.unitDefinitions}
    assert {"s", "N", "kg", "m"} <= units
    assert ("m/s^a" if variant == "fractional" else "m/s") in units
    names = {v.name for v in md.modelVariables}
    if variant == "fractional":  # every variable of the table, under our names
        assert names == {v.name for v in VARIABLES}
    else:
        assert "alpha" not in names and {"F_north", "pos_up", "vel_east", "mass"} <= names


def test_package_holds_binary_sources_and_description(fractional_fmu):
    with zipfile.ZipFile(fractional_fmu) as zf:
        names = set(zf.namelist())
    assert "modelDescription.xml" in names
    assert "binaries/linux64/FractionalUAVPlant.so" in names
    want = {f"sources/{p.name}" for p in source_files()}  # fmu/sources and the shared kernel
    assert want and want <= names


def test_no_binary_is_committed():
    out = subprocess.run(["git", "ls-files", "fmu"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    assert not [f for f in out.split() if f.endswith((".fmu", ".so", ".o", ".dll", ".dylib"))]


def test_cache_is_keyed_by_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("FOMUAV_CACHE", str(tmp_path))
    first = cached_fmu("integer")
    stamp = first.stat().st_mtime_ns
    assert cached_fmu("integer") == first and first.stat().st_mtime_ns == stamp  # not rebuilt
    assert first.parent == tmp_path and first.name.startswith("IntegerUAVPlant-")


def test_missing_compiler_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc-anywhere")
    with pytest.raises(FMUError, match=r"no C compiler found.*no-such-cc-anywhere"):
        find_compiler()
    with pytest.raises(FMUError, match="no C compiler"):
        build_fmu(tmp_path / "x.fmu")


def test_cli_build_info_validate(tmp_path, capsys):
    out = tmp_path / "I.fmu"
    assert cli.main(["fmu", "build", "--variant", "integer", "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    assert out.is_file() and (tmp_path / "I.map.toml").is_file()  # the sidecar mapping
    assert cli.main(["fmu", "validate", str(out)]) == 0
    assert "0 problem(s)" in capsys.readouterr().out
    assert cli.main(["fmu", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "IntegerUAVPlant" in text and "F_north" in text
    assert cli.main(["fmu", "validate", str(tmp_path / "none.fmu")]) == 2
    assert "no such FMU" in capsys.readouterr().err
