"""Which plant the emulator steps: ``python`` (the core's FractionalPlant) or ``fmu:PATH``.

Both have the contract of docs/ARCHITECTURE.md ("Plants"): ``reset() -> PlantOutput`` and
``step(u_c (n, 3) N NEU, k) -> PlantOutput``. The FMU driver (``fmu.plant.FMUPlant``) is imported
only when asked for, so the emulator runs without fmpy being importable.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from fomuav_link.errors import ConfigError
from fomuav_link.model.plant import FractionalPlant
from fomuav_link.scenario import Scenario

__all__ = ["make_plant", "parse_plant_spec"]


def parse_plant_spec(spec: str) -> tuple[str, str | None]:
    """``python`` -> ("python", None); ``fmu:PATH`` -> ("fmu", PATH); ``fmu`` -> ("fmu", None), the
    project's own plant FMU (built and cached by ``fmu.plant``); ConfigError otherwise."""
    if spec in ("python", "fmu"):
        return spec, None
    if spec.startswith("fmu:") and len(spec) > 4:
        return "fmu", spec[4:]
    raise ConfigError(f"--plant: expected 'python', 'fmu' or 'fmu:PATH', got {spec!r}")


def make_plant(spec: str, scenario: Scenario, vehicle_ids: Sequence[int]):
    """The plant of followers ``vehicle_ids`` of ``scenario`` (not yet reset). The caller closes it
    (``close()``) if it has such a method (the FMU plant does)."""
    kind, path = parse_plant_spec(spec)
    if kind == "python":
        return FractionalPlant.from_scenario(scenario, list(vehicle_ids))
    try:
        module = importlib.import_module("fomuav_link.fmu.plant")
        fmu_plant = module.FMUPlant
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"--plant {spec}: the FMU plant driver fmu.plant.FMUPlant is not available ({exc})") from None
    return fmu_plant(path, scenario, list(vehicle_ids))
