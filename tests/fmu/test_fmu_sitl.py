"""The swapped plant FMU (other port names, a = 1) under ``fomuav sitl --plant fmu:PATH``: a real
vehicle process found its mapping beside the FMU, flew it in lockstep over MAVLink, and its recorded
states are the FMUPlant's for the setpoints it received, bit for bit."""

import shutil
import sys
from pathlib import Path

import numpy as np
from fomuav_link.fmu.mapping import render_mapping, variant_mapping
from fomuav_link.fmu.plant import FMUPlant, sidecar_mapping_path

from fomuav_link.scenario import apply_overrides, dump_scenario_toml, load_scenario
from fomuav_link.transport import wire

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl"))
from mavclient import Client, free_port_block, spawn_sitl, stop

from fomuav_link.transport.wire import TYPEMASK_FORCE_SET as FORCE_SET

STEPS = 30


def test_sitl_vehicle_flies_the_swapped_fmu(integer_fmu, tmp_path):
    sc = apply_overrides(load_scenario("example2"), duration=1.0)
    scenario_file = tmp_path / "ex2.toml"
    scenario_file.write_text(dump_scenario_toml(sc))
    path = tmp_path / "Swapped.fmu"
    shutil.copy(integer_fmu, path)
    sidecar_mapping_path(path).write_text(render_mapping(variant_mapping("integer")))
    base = free_port_block(1)
    logs = tmp_path / "logs"
    proc = spawn_sitl(
        [
            "--id",
            "0",
            "--port",
            str(base),
            "--scenario",
            str(scenario_file),
            "--steps",
            str(STEPS),
            "--plant",
            f"fmu:{path}",
        ],
        logs,
    )
    force = wire.neu_to_ned(np.array([0.6, -0.3, 26.0]))
    try:
        with Client(base) as client:
            client.connect()
            client.arm(1)
            for k in range(STEPS + 1):
                client.wait_for("LOCAL_POSITION_NED", lambda m, k=k: m.time_boot_ms == k * 10, timeout=20.0)
                if k < STEPS:
                    client.send(
                        client.mav.set_position_target_local_ned_encode(
                            k * 10, 1, 1, 1, FORCE_SET, 0, 0, 0, 0, 0, 0, force[0], force[1], force[2], 0, 0
                        )
                    )
    finally:
        rc, err = stop(proc)
    assert rc == 0, err
    data = np.load(logs / "vehicle_0.npz")
    assert data["x"].shape == (STEPS + 1, 3)
    with FMUPlant(path, sc, [0]) as fp:
        xs = [fp.reset().x[0]]
        for k in range(STEPS):
            xs.append(fp.step(data["u_c"][k][None], k).x[0])
    assert np.array_equal(np.array(xs), data["x"])
    assert data["x"][-1, 2] > data["x"][0, 2]  # it climbed: 26 N x 0.75 > 1.8 kg x g
