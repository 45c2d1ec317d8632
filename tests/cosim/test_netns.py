"""Two hosts, emulated: half of the processes in another network namespace, joined by a veth pair.

The vehicles, the zenoh router (the launcher) and the even-numbered UAV processes run in this
namespace; the odd-numbered ones run in a fresh namespace (``ip netns exec``) and reach the
vehicles (MAVLink/UDP) and the router (zenoh/TCP) across the veth link. The trajectories must
still match the in-process simulator to 1e-9 m, as the single-host run does. Needs root and
``ip``; the namespace is removed in ``finally``.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess

import numpy as np
import pytest
from fomuav_link.launch.run_cli import RunOptions, run_distributed
from fomuav_link.launch.swarm import swarm_scenario, with_fields

from fomuav_link.scenario import apply_overrides
from fomuav_link.sim import simulate


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def namespace():
    if shutil.which("ip") is None:
        pytest.skip("the 'ip' tool (iproute2) is not installed")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    tag = f"{os.getpid() % 10000}{random.randrange(100)}"
    ns, a, b = f"fomuav{tag}", f"fva{tag}", f"fvb{tag}"
    subnet = f"10.{random.randrange(100, 250)}.{random.randrange(1, 250)}"
    try:
        _ip("netns", "add", ns)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"cannot create a network namespace here: {exc.stderr.strip()}")
    try:
        _ip("link", "add", a, "type", "veth", "peer", "name", b)
        _ip("link", "set", b, "netns", ns)
        _ip("addr", "add", f"{subnet}.1/24", "dev", a)
        _ip("link", "set", a, "up")
        _ip("netns", "exec", ns, "ip", "addr", "add", f"{subnet}.2/24", "dev", b)
        _ip("netns", "exec", ns, "ip", "link", "set", b, "up")
        _ip("netns", "exec", ns, "ip", "link", "set", "lo", "up")
        yield ns, f"{subnet}.1"
    finally:
        subprocess.run(["ip", "link", "del", a], capture_output=True)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@pytest.mark.slow
def test_half_the_processes_in_another_namespace_match_the_simulation(tmp_path, namespace, port_block):
    ns, host = namespace
    sc = apply_overrides(swarm_scenario(3, 1, duration=0.5), switching="boundary")
    sc = with_fields(
        sc,
        sitl={"host": host, "base_port": port_block(3)},
        zenoh={"host": host, "topology": "router", "base_port": port_block(5)},
        run={"start_timeout": 120.0},
    )
    moved = []

    def wrap(name: str) -> tuple[str, ...]:
        if name.split()[-1].isdigit() and int(name.split()[-1]) % 2 == 1:
            moved.append(name)
            return ("ip", "netns", "exec", ns)
        return ()

    run = run_distributed(sc, tmp_path, RunOptions(wrap=wrap), plots=False, csv=False)
    assert sorted(moved) == ["controller 1", "leader 3"]
    assert run.supervision.status == "completed", run.supervision.message
    ref = simulate(sc, wire="mavlink")
    assert np.max(np.abs(run.result.x - ref.x)) <= 1e-9
    # the moved controllers really talked across the veth: their vehicle saw a peer on the far side
    summary = (tmp_path / "vehicles" / "vehicle_1_summary.json").read_text()
    assert host.rsplit(".", 1)[0] + ".2" in summary
