"""``[run] followers_per_process = K``: K followers in one controller process, vectorised, give the
same numbers to the last bit as one follower a process and as the in-process simulator."""

from __future__ import annotations

import json

import pytest
from fomuav_link.launch.run_cli import RunOptions, build_plan, run_distributed
from fomuav_link.launch.swarm import with_fields

from fomuav_link.errors import ScenarioError
from fomuav_link.scenario import apply_overrides, load_scenario
from fomuav_link.sim import simulate


def _example2(port_block, k: int, duration: float = 0.5):
    sc = apply_overrides(load_scenario("example2"), duration=duration, switching="boundary")
    n = len(sc.followers) + len(sc.leaders)
    return with_fields(
        sc,
        sitl={"base_port": port_block(n), "lockstep_timeout": 5.0},
        zenoh={"base_port": port_block(n + 1)},
        run={"start_timeout": 120.0, "followers_per_process": k},
        vehicle={"setpoint_timeout": 5.0},
    )


@pytest.mark.slow
def test_k_followers_a_process_equal_one_a_process_and_the_simulator(tmp_path, port_block):
    runs = {}
    for k in (1, 4):
        sc = _example2(port_block, k)
        run = run_distributed(sc, tmp_path / f"k{k}", plots=False, csv=False)
        assert run.supervision.status == "completed", run.supervision.message
        runs[k] = run
        procs = json.loads((tmp_path / f"k{k}" / "processes.json").read_text())
        names = [p["name"] for p in procs["processes"]]
        ctl = [n for n in names if n.startswith("controller")]
        assert len(ctl) == (10 if k == 1 else 3), names  # 10 followers: 4 + 4 + 2 a process
    ref = simulate(_example2(port_block, 1), wire="mavlink")
    for k, run in runs.items():
        for name in ("x", "v", "u_c", "m_hat", "s", "e"):
            got, want = getattr(run.result, name), getattr(ref, name)
            assert got.shape == want.shape and got.tobytes() == want.tobytes(), f"K={k}: {name}"
    assert runs[4].result.x.tobytes() == runs[1].result.x.tobytes()


def test_the_plan_groups_followers_in_id_order(tmp_path, port_block):
    sc = _example2(port_block, 4)
    specs = build_plan(sc, tmp_path / "s.toml", tmp_path, RunOptions())
    groups = [s.uavs for s in specs if s.name.startswith("controller")]
    assert groups == [(0, 1, 2, 3), (4, 5, 6, 7), (8, 9)]
    argv = next(s.argv for s in specs if s.name == "controllers 0,1,2,3")
    assert argv[argv.index("--id") + 1] == "0,1,2,3"


def test_followers_per_process_is_checked():
    with pytest.raises(ScenarioError, match=r"run\.followers_per_process"):
        with_fields(load_scenario("example2"), run={"followers_per_process": 0})
    with pytest.raises(ScenarioError, match="lockstep"):
        with_fields(load_scenario("example2"), run={"followers_per_process": 2}, clock={"mode": "realtime"})


def test_vehicle_processes_n_shards_the_emulator_in_id_order(tmp_path, port_block):
    sc = with_fields(_example2(port_block, 1), run={"vehicle_processes": 3})
    specs = build_plan(sc, tmp_path / "s.toml", tmp_path, RunOptions())
    veh = [(s.name, s.argv[s.argv.index("--ids") + 1]) for s in specs if s.name.startswith("vehicle")]
    assert veh == [("vehicles 0-3", "0,1,2,3"), ("vehicles 4-6", "4,5,6"), ("vehicles 7-9", "7,8,9")]
    assert with_fields(sc, run={"vehicle_processes": "per-uav"}).run.vehicle_groups(sc.follower_ids) == [
        (i,) for i in range(10)
    ]
    with pytest.raises(ScenarioError, match="vehicle_processes"):
        with_fields(sc, run={"vehicle_processes": 0})
    with pytest.raises(ScenarioError, match="vehicle_processes"):
        with_fields(sc, run={"vehicle_processes": "two"})


@pytest.mark.slow
def test_sharded_emulators_and_grouped_followers_equal_the_simulator(tmp_path, port_block):
    sc = with_fields(_example2(port_block, 5), run={"vehicle_processes": 2})
    run = run_distributed(sc, tmp_path / "run", plots=False, csv=False)
    assert run.supervision.status == "completed", run.supervision.message
    ref = simulate(_example2(port_block, 1), wire="mavlink")
    assert run.result.x.tobytes() == ref.x.tobytes()
    assert run.result.u_c.tobytes() == ref.u_c.tobytes()
