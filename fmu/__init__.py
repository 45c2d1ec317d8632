"""The plant of SPEC section 2 as an FMI 2.0 / 3.0 co-simulation FMU, and its driver.

- ``sources/``: the C code (``FractionalUAVPlant``): FMI glue, variables, the SOE tables; the
  memory steps and the physics are the shared kernel ``fomuav_link/fractional/csrc`` (the file
  the Python plant runs), compiled in.
- ``variables.py``: the variable table (source of modelDescription.xml and ``sources/variables.h``).
- ``build.py``: compile with the system C compiler against fmpy's FMI headers, pack, cache.
- ``plant.py``: :class:`FMUPlant`, the plant contract of docs/ARCHITECTURE.md through fmpy.
- ``contract.py``: the minimal port contract, what a swapped FMU lacks (the table), bad-FMU checks.
- ``mapping.py``: our port names -> another FMU's names, with a sign/scale per port.
- ``template.py``: ``fomuav fmu map-template`` (guessed mappings).
- ``ssp.py``: the plants of a scenario as an SSP 1.0 package.
- ``quadrotor.py``: a second plant FMU of our own (an integer-order rigid-body quadrotor).
- ``cli.py``: ``fomuav fmu build|path|info|validate|map-template|ssp``.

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
