"""Mapping another plant FMU without writing the mapping by hand: ``fomuav fmu map-template``
guesses names, NED signs and unit factors; its output, used as it is (``--fmu-map`` or the
scenario's ``[plant.fmu.map]``), drives an FMU with other names and NED outputs to the same
trajectory as our FMU, bit for bit."""

import tomllib
import zipfile

import fmpy
import numpy as np
import pytest
from fomuav_link.fmu.contract import resolve_contract
from fomuav_link.fmu.mapping import load_mapping, resolve_mapping
from fomuav_link.fmu.plant import FMUPlant, vehicle_params

from fomuav_link.cli import main
from fomuav_link.errors import ConfigError, FMUVariableError
from fomuav_link.results import RunResult
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict


@pytest.fixture(scope="module")
def template(ned_fmu, tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "ned.map.toml"
    assert main(["fmu", "map-template", str(ned_fmu), "--out", str(path)]) == 0
    return path


def test_the_template_guesses_names_ned_signs_and_nothing_else(template):
    m = load_mapping(template)
    assert m["u_c_x"].name == "F_north" and m["u_c_z"].name == "F_down" and m["u_c_z"].scale == -1.0
    assert m["z"].name == "pos_down" and m["z"].scale == -1.0 and m["x"].scale is None
    assert m["vz"].scale == -1.0 and m["u_z"].scale == -1.0 and m["m_true"].name == "mass"
    assert m["saturated_z"].name == "clip_down" and m["saturated_z"].scale is None  # no sign on a flag
    assert "alpha" not in m  # found under its own name: the contract matches it


@pytest.mark.slow
def test_the_template_as_fmu_map_gives_our_fmus_closed_loop_trajectory(ned_fmu, template, tmp_path):
    common = ["sim", "example2", "--duration", "4", "--no-plots", "--no-csv", "--quiet"]
    assert main([*common, "--plant", "fmu", "--out", str(tmp_path / "ours")]) == 0
    argv = [*common, "--plant", f"fmu:{ned_fmu}", "--fmu-map", str(template), "--strict"]
    assert main([*argv, "--out", str(tmp_path / "ned")]) == 0  # strict: conversions are not missing features
    ours, ned = RunResult.load(tmp_path / "ours"), RunResult.load(tmp_path / "ned")
    assert ned.status.value == "completed" and ned.absent == ()
    for name in ("x", "v", "u_c", "u_applied", "m_true", "saturated"):
        assert np.array_equal(getattr(ours, name), getattr(ned, name)), name
    assert np.ptp(ned.x[:, :, 2]) > 0.1  # it flew (z up, although the FMU says down)
    assert "u_c_z = -1 * F_down" in (tmp_path / "ned" / "plant_contract.md").read_text()


def test_scenario_plant_fmu_map_table_and_its_precedence(ned_fmu, template):
    base = apply_overrides(load_scenario("example2"), duration=0.2)
    data = scenario_to_dict(base)
    data["plant"] = {"fmu": {"map": tomllib.loads(template.read_text())["map"]}}
    sc = parse_scenario(data)
    u = np.tile([0.5, -0.5, 22.0], (2, 1))
    with FMUPlant(None, base, [2, 7]) as ours, FMUPlant(ned_fmu, sc, [2, 7]) as ned:
        a, b = ours.reset(), ned.reset()
        for k in range(20):
            a, b = ours.step(u, k), ned.step(u, k)
            assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
    # an explicit mapping replaces the scenario's: here it drops the sign and the run says so
    wrong = FMUPlant(ned_fmu, sc, [2], mapping=dict(load_mapping(template), z="pos_down"))
    assert wrong.contract.positions[2].scale == 1.0
    data["plant"]["fmu"]["map"]["nonsense"] = "x"
    with pytest.raises(ConfigError, match=r"\[plant.fmu.map\].*unknown name 'nonsense'"):
        _ = FMUPlant(ned_fmu, parse_scenario(data), [2]).contract


def _with_units(src, dst, units):
    """A copy of an FMU whose modelDescription declares other units for some variables."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                xml = data.decode()
                defs = "".join(f'<Unit name="{u}"/>' for u in sorted(set(units.values())))
                xml = xml.replace("<UnitDefinitions>", "<UnitDefinitions>" + defs, 1)
                for name, unit in units.items():
                    head = f'name="{name}"'
                    i = xml.index(head)
                    j = xml.index('unit="', i) + len('unit="')
                    xml = xml[:j] + unit + xml[xml.index('"', j) :]
                data = xml.encode()
            zout.writestr(item, data)
    return dst


def test_declared_units_give_the_scale_and_a_wrong_dimension_is_refused(ned_fmu, template, tmp_path):
    sc = apply_overrides(load_scenario("example2"), duration=0.2)
    names = sorted(vehicle_params(sc, 0))
    kn = _with_units(ned_fmu, tmp_path / "kN.fmu", {"F_north": "kN", "pos_east": "mm"})
    md = fmpy.read_model_description(str(kn))
    c = resolve_contract(md, load_mapping(template), names)
    assert c.inputs[0].scale == 1000.0 and c.positions[1].scale == 0.001
    assert any(r.item == "conversions" and "u_c_x = 1000 * F_north" in r.missing for r in c.rows)
    bad = _with_units(ned_fmu, tmp_path / "bad.fmu", {"pos_north": "kg"})
    with pytest.raises(FMUVariableError, match="'x' -> 'pos_north': the FMU declares unit 'kg', ours is 'm'"):
        resolve_contract(fmpy.read_model_description(str(bad)), load_mapping(template), names)
    # an explicit scale in the mapping wins over the declared unit
    explicit = resolve_mapping(dict(load_mapping(template), x={"name": "pos_north", "scale": 2.0}))
    assert resolve_contract(fmpy.read_model_description(str(bad)), explicit, names).positions[0].scale == 2.0
