"""Scenarios of any size for tests and benchmarks, generated from Example 2.

:func:`swarm_scenario` keeps Example 2's vehicles, controller and leader trajectories and builds
``n_followers`` followers on a line between the leaders (initial positions as Example 2's
formula), a bidirectional chain 0-1-...-(nf-1), every leader heard by two followers spread along
the chain (so every follower is reachable, Assumption 4.1), ids followers first, then leaders.
"""

from __future__ import annotations

import math

from fomuav_link.errors import ConfigError
from fomuav_link.scenario import Scenario, load_scenario, parse_scenario, scenario_to_dict

__all__ = ["swarm_scenario", "with_fields"]


def with_fields(sc: Scenario, **sections: dict) -> Scenario:
    """``sc`` with fields replaced section by section, e.g. ``zenoh={"base_port": 20000}``, re-validated.
    ``vehicle`` changes apply to the default vehicle and to every follower's resolved vehicle."""
    data = scenario_to_dict(sc)
    for section, values in sections.items():
        data.setdefault(section, {}).update(values)
        if section == "vehicle":
            for f in data.get("followers", []):
                f.setdefault("vehicle", {}).update(values)
    return parse_scenario(data)


def swarm_scenario(
    n_followers: int,
    n_leaders: int = 2,
    *,
    dt: float = 0.01,
    duration: float = 60.0,
    plant_substeps: int | None = None,
    delay: float | None = None,
    name: str | None = None,
) -> Scenario:
    """Example 2 scaled to ``n_followers`` followers and ``n_leaders`` leaders (see the module doc)."""
    if n_followers < 1 or n_leaders < 1:
        raise ConfigError(f"n_followers, n_leaders: need at least one of each, got {n_followers}, {n_leaders}")
    base = scenario_to_dict(load_scenario("example2"))
    base.pop("followers")
    base["name"] = name or f"swarm{n_followers}x{n_leaders}"
    base["description"] = f"Example 2 scaled: {n_followers} followers, {n_leaders} leaders (generated)"
    base["clock"]["dt"] = dt
    base["clock"]["duration"] = duration
    if plant_substeps is not None:
        base["clock"]["plant_substeps"] = plant_substeps
    if delay is not None:
        base["network"]["delay"] = delay
    vehicle = base["vehicle"]
    base["followers"] = [
        {
            "id": i,
            "x0": [-6.0 + 0.5 * (i + 1) * 10 / n_followers, 3.0 - 0.3 * (i + 1) * 10 / n_followers, 1.0],
            "vehicle": vehicle,
        }
        for i in range(n_followers)
    ]
    traj = base["leaders"][0]["trajectory"]
    base["leaders"] = [
        {"id": n_followers + k, "trajectory": {**traj, "phase": 2 * math.pi * k / n_leaders}} for k in range(n_leaders)
    ]
    links = []
    for i in range(n_followers):
        for j in (i - 1, i + 1):
            if 0 <= j < n_followers:
                links.append({"sender": j, "receiver": i})
    for k in range(n_leaders):
        for r in sorted({(k * n_followers) // n_leaders, ((2 * k + 1) * n_followers) // (2 * n_leaders)}):
            links.append({"sender": n_followers + k, "receiver": r})
    base["network"]["links"] = links
    base["zenoh"]["run"] = base["name"]
    return parse_scenario(base)
