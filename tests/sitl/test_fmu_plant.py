"""``--plant fmu:PATH``: the same vehicle process stepping the plant FMU through fmpy."""

from __future__ import annotations

import numpy as np
import pytest
from mavclient import Client, free_port_block, stop
from sitl_scenarios import clean_scenario_dict

from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import parse_scenario

STEPS = 15


@pytest.fixture(scope="module")
def plant_fmu():
    from fomuav_link.fmu import build  # our own package: a broken install must fail, not skip

    try:
        build.find_compiler()
    except Exception as exc:  # a real precondition: no C compiler, no FMU
        pytest.skip(f"no C compiler to build the plant FMU: {exc}")
    return build.cached_fmu()


def test_fmu_plant_matches_python_plant(scenario_file, vehicles, plant_fmu):
    proc, base, logs = vehicles.start(
        "0", "--scenario", str(scenario_file), "--steps", str(STEPS), "--plant", f"fmu:{plant_fmu}"
    )
    with Client(base) as c:
        c.connect(timeout=20.0)
        c.arm(1)
        for k in range(STEPS):
            c.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == 10 * k)
            c.send(c.mav.set_position_target_local_ned_encode(10 * k, 1, 1, 1, 512, *[0.0] * 6, 0.3, -0.2, -19.0, 0, 0))
        c.wait_for("LOCAL_POSITION_NED", lambda m: m.time_boot_ms == 10 * STEPS)
    rc, err = stop(proc)
    assert rc == 0, err
    d = np.load(logs / "vehicle_0.npz")
    plant = FractionalPlant.from_scenario(parse_scenario(clean_scenario_dict()), [0])
    plant.reset()
    xs = [plant.step(d["u_c"][k][None], k).x[0] for k in range(STEPS)]
    assert np.abs(np.array(xs) - d["x"][1:]).max() <= 1e-9  # SPEC 6: FMU = Python plant to 1e-9 m
    assert np.abs(d["x"][-1] - d["x"][0]).max() > 1e-3


def test_missing_fmu_is_a_clear_error(tmp_path, capsys):
    from fomuav_link.cli import main as fomuav_main

    port = free_port_block(1)
    argv = [
        "sitl",
        "--id",
        "0",
        "--port",
        str(port),
        "--plant",
        f"fmu:{tmp_path / 'nope.fmu'}",
        "--log-dir",
        str(tmp_path),
    ]
    rc = fomuav_main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and "nope.fmu" in err and "no such FMU file" in err
