"""Which plant a vehicle process (or ``fomuav sim``) steps: the one parser of ``--plant``.

    python        the core's FractionalPlant (default)
    fmu           the project's own plant FMU (built and cached on first use)
    fmu:PATH      any FMU with the plant's ports (fomuav_link/fmu/README.md)

``sim``, ``sitl`` and ``run`` all parse the flag here (:func:`parse_plant_spec`) and build the
plant here (:func:`make_plant`). Both plants have the :class:`~fomuav_link.model.plant.Plant`
contract. The FMU driver (``fomuav_link.fmu.plant.FMUPlant``) is imported only when asked for, so
the emulator runs without fmpy being importable.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from fomuav_link.errors import ConfigError
from fomuav_link.model.plant import FractionalPlant, Plant
from fomuav_link.scenario import Scenario

__all__ = ["PlantSpec", "parse_plant_spec", "make_plant"]


@dataclass(frozen=True)
class PlantSpec:
    """``kind`` ``python`` | ``fmu``; ``path`` the FMU file (None: the project's own FMU)."""

    kind: str
    path: Path | None = None

    def __str__(self) -> str:
        return self.kind if self.path is None else f"{self.kind}:{self.path}"

    def resolved(self) -> PlantSpec:
        """With the project's own FMU built (cached) and named: done once by a launcher, so that
        vehicle processes do not race to build it."""
        if self.kind != "fmu" or self.path is not None:
            return self
        from fomuav_link.fmu.build import cached_fmu

        return PlantSpec("fmu", cached_fmu())


def parse_plant_spec(spec: str | PlantSpec) -> PlantSpec:
    """``python`` | ``fmu`` | ``fmu:PATH`` -> :class:`PlantSpec`; ConfigError naming ``--plant``."""
    if isinstance(spec, PlantSpec):
        return spec
    if spec == "python":
        return PlantSpec("python")
    if spec == "fmu":
        return PlantSpec("fmu")
    if spec.startswith("fmu:") and len(spec) > 4:
        return PlantSpec("fmu", Path(spec[4:]))
    raise ConfigError(f"--plant: expected 'python', 'fmu' or 'fmu:PATH', got {spec!r}")


def make_plant(
    spec: str | PlantSpec,
    scenario: Scenario,
    vehicle_ids: Sequence[int] | None = None,
    fmu_map: str | Path | None = None,
    strict: bool = False,
) -> Plant:
    """The plant of followers ``vehicle_ids`` (default all) of ``scenario``, not yet reset. The
    caller closes it (``close()``) if it has such a method (the FMU plant does). ``fmu_map`` /
    ``strict``: the FMU plant's ``mapping`` and ``strict`` (fmu/plant.py); ConfigError with the
    python plant."""
    ps = parse_plant_spec(spec)
    ids = list(scenario.follower_ids if vehicle_ids is None else vehicle_ids)
    if ps.kind == "python":
        if fmu_map is not None or strict:
            raise ConfigError("--fmu-map / --strict: only with --plant fmu[:PATH]")
        return FractionalPlant.from_scenario(scenario, ids)
    if ps.path is not None and not ps.path.is_file():
        raise ConfigError(f"--plant {ps}: no such FMU file")
    try:
        fmu_plant = importlib.import_module("fomuav_link.fmu.plant").FMUPlant
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"--plant {ps}: the FMU plant driver FMUPlant is not available ({exc})") from None
    path = None if ps.path is None else str(ps.path)
    return fmu_plant(path, scenario, ids, mapping=fmu_map, strict=strict)
