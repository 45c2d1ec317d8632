"""The plant of SPEC section 2 as an FMI 2.0 co-simulation FMU, and its driver.

- ``sources/``: the C code (``FractionalUAVPlant``), a transcription of
  ``fomuav_link.model`` and ``fomuav_link.fractional`` (same formulas, same order).
- ``variables.py``: the variable table (source of modelDescription.xml and ``sources/variables.h``).
- ``build.py``: compile with the system C compiler against fmpy's FMI headers, pack, cache.
- ``plant.py``: :class:`FMUPlant`, the plant contract of docs/ARCHITECTURE.md through fmpy.
- ``mapping.py``: our port names -> another FMU's names.
- ``cli.py``: ``fomuav fmu build|path|info|validate``.

Importing this package does not import fmpy (``FMUPlant`` loads it on first use).
"""

from .build import build_fmu, cached_fmu
from .mapping import load_mapping, resolve_mapping, variant_mapping
from .plant import FMUPlant, vehicle_params
from .variables import VARIANTS, Variant

__all__ = [
    "FMUPlant",
    "vehicle_params",
    "build_fmu",
    "cached_fmu",
    "load_mapping",
    "resolve_mapping",
    "variant_mapping",
    "VARIANTS",
    "Variant",
]
