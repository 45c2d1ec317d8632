"""Scenarios of the SITL tests (a module of its own: ``conftest`` is not importable by name
when several test folders are collected together)."""

from __future__ import annotations

from fomuav_link.scenario import load_scenario, scenario_to_dict

PAYLOAD = 0.3  # kg, constant
WIDE = 100.0  # N, saturation far away


def clean_scenario_dict(**clock) -> dict:
    """Example 2 with faults, bias, disturbances and payload changes off (constant payload)."""
    d = scenario_to_dict(load_scenario("example2"))
    v = d["vehicle"]
    v["effectiveness"] = [1.0, 1.0, 1.0]
    v["bias"] = {}
    v["disturbance"] = {}
    v["payload"] = [{"t": 0.0, "mass": PAYLOAD}]
    v["saturation"] = {"lower": [-WIDE] * 3, "upper": [WIDE] * 3}
    for f in d["followers"]:
        f["vehicle"] = dict(v)
    d["clock"].update({"duration": 1.0, **clock})
    return d
