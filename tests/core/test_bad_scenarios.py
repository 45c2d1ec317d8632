"""A table of bad scenario files: ``fomuav run`` refuses each with exit 2, naming the field,
before any process starts (no run directory is even created)."""

from __future__ import annotations

import subprocess
import sys

import pytest
import tomli_w

from fomuav_link.cli import main as cli_main
from fomuav_link.scenario import load_scenario, scenario_to_dict


def _base() -> dict:
    d = scenario_to_dict(load_scenario("example2"))
    for f in d["followers"]:  # keep the per-follower copies in step with the default vehicle
        f.pop("vehicle", None)
    return d


def _set(path: str, value):
    def edit(d: dict) -> dict:
        keys = path.split(".")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        node[keys[-1]] = value
        return d

    return edit


def _unreachable(d: dict) -> dict:
    # follower 9 hears only follower 8, and 8 only 9: no leader reaches them
    links = [ln for ln in d["network"]["links"] if ln["receiver"] not in (8, 9)]
    d["network"]["links"] = links + [{"sender": 8, "receiver": 9}, {"sender": 9, "receiver": 8}]
    return d


# (case id, edit of Example 2 or raw file bytes, field named in the message)
CASES = [
    ("non_utf8", b'name = "caf\xe9"\n', "not UTF-8"),
    ("not_toml", b"name = = 1\n", "not valid TOML"),
    ("too_large", b"# " + b"x" * (5 * 1024 * 1024) + b"\n", "more than a scenario file can be"),
    ("huge_duration", _set("clock.duration", 1e9), "clock.duration"),
    ("memory_of_a_long_run", _set("clock.duration", 1e5), "clock.duration: the run would need about"),
    (
        "memory_of_full_history",
        lambda d: _set("numerics.memory", "full")(_set("clock.duration", 1e5)(d)),
        "numerics.memory",
    ),
    ("huge_delay", _set("network.delay", 1e6), "network.delay"),
    ("huge_link_delay", _set("network.links.0.delay", 1e6), "network.links[0].delay"),
    ("negative_delay_names_the_network", _set("network.delay", -0.1), "network.delay: must be >= 0"),
    ("nn_centres_100000", _set("controller.nn.centres", 100000), "controller.nn.centres"),
    (
        "dt_not_whole_ms_in_lockstep",
        _set("clock.dt", 0.0015),
        "clock.dt: lockstep needs a whole number of milliseconds",
    ),
    ("plant_substeps_huge", _set("clock.plant_substeps", 100000), "clock.plant_substeps"),
    ("duration_0_1", _set("clock.duration", 0.1), "clock.duration: must be > 0.1 s with memory 'soe'"),
    ("duration_0_05", _set("clock.duration", 0.05), "clock.duration"),
    ("base_port_plus_id_over_65535", _set("sitl.base_port", 65530), "sitl.base_port: 65530 + vehicle id 9"),
    ("zenoh_ports_over_65535", _set("zenoh.base_port", 65530), "zenoh.base_port"),
    ("peer_timeout_0", _set("sitl.peer_timeout", 0.0), "sitl.peer_timeout"),
    ("unresolvable_sitl_host", _set("sitl.host", "no-such-host.invalid"), "sitl.host: host 'no-such-host.invalid'"),
    ("unresolvable_zenoh_host", _set("zenoh.host", "no-such-host.invalid"), "zenoh.host"),
    ("bad_out_endpoint", _set("sitl.out", ["udp:14550"]), "sitl.out[0]"),
    ("unresolvable_out_endpoint", _set("sitl.out", ["udp:no-such-host.invalid:14550"]), "sitl.out[0]"),
    ("unreachable_follower", _unreachable, "network.links"),
    ("home_latitude_200", _set("sitl.home", [200.0, 8.5, 488.0]), "sitl.home: latitude"),
    ("home_longitude_400", _set("sitl.home", [47.4, 400.0, 488.0]), "sitl.home: longitude"),
    ("max_thrust_cannot_lift", _set("vehicle.max_thrust", 1e-3), "followers[0].vehicle.max_thrust"),
    ("start_timeout_0", _set("run.start_timeout", 0.0), "run.start_timeout"),
    ("zenoh_run_not_a_key", _set("zenoh.run", "a/b*"), "zenoh.run"),
    ("max_peers_0", _set("sitl.max_peers", 0), "sitl.max_peers"),
    (
        "insecure_with_a_key",
        lambda d: _set("sitl.insecure", True)(_set("sitl.signing_key", "ab" * 32)(d)),
        "sitl.insecure",
    ),
    ("signing_key_not_hex", _set("sitl.signing_key", "zz" * 32), "sitl.signing_key"),
]


@pytest.mark.parametrize("edit, field", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_scenario_exits_2_naming_its_field_before_anything_starts(tmp_path, capsys, edit, field):
    path = tmp_path / "bad.toml"
    path.write_bytes(edit if isinstance(edit, bytes) else tomli_w.dumps(edit(_base())).encode())
    out = tmp_path / "run"
    rc = cli_main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert field in err, err
    assert err.startswith("fomuav run: error: ") and err.count("\n") == 1, err
    assert not out.exists()


def test_the_table_is_large_enough_and_the_good_file_passes(tmp_path):
    assert len(CASES) >= 25
    path = tmp_path / "good.toml"
    path.write_bytes(tomli_w.dumps(_base()).encode())
    load_scenario(path)  # the base of every case is valid: each case fails for its own field


def test_a_non_utf8_file_exits_2_from_a_real_process(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    proc = subprocess.run([sys.executable, "-m", "fomuav_link", "run", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "not UTF-8" in proc.stderr and "Traceback" not in proc.stderr
