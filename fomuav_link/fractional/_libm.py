"""The C library's ``tgamma``, which Python's ``math`` module does not call (private).

Everything the fractional tables compute (``exp, expm1, log, log1p, pow, sin, sqrt``) goes
through Python's ``math``, which calls the C library (libm) for these functions, so the FMU's C
code (``fmu/sources``, linked against the same libm) gets the same doubles. ``Gamma`` is the
exception: CPython's ``math.gamma`` is its own Lanczos approximation, not libm's ``tgamma``, and
the two differ in the last bit for most arguments (measured here, glibc: 70 % of 1e5 random
``x`` in (0.01, 5); for the plant's ``Gamma(2.9)`` by one ulp).

Of the two ways to make both sides agree -- call libm's ``tgamma`` from Python, or re-implement
CPython's Lanczos code in C -- this module does the first: it is one foreign call, the C code
stays plain C99 (``tgamma``), and any other C or Fortran tool linked against the platform libm
reproduces our tables; copying CPython's algorithm would tie the FMU to one interpreter's
private code.

:func:`tgamma` loads libm with ``ctypes.CDLL(ctypes.util.find_library("m"))`` on first use
(no I/O at import). Fallback, where no libm can be found or loaded (e.g. a platform without a
``libm`` shared object): ``math.gamma``, a correct Gamma to ~1 ulp whose last bit may differ
from a C build's; :func:`tgamma_source` says which one is in use.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
from collections.abc import Callable

__all__ = ["tgamma", "tgamma_source"]


@functools.lru_cache(maxsize=1)
def _load() -> tuple[Callable[[float], float], str]:
    name = ctypes.util.find_library("m")
    if name:
        try:
            fn = ctypes.CDLL(name).tgamma
        except (OSError, AttributeError):
            pass
        else:
            fn.restype = ctypes.c_double
            fn.argtypes = [ctypes.c_double]
            return fn, name
    return math.gamma, "math.gamma (fallback: no libm tgamma found)"


def tgamma(x: float) -> float:
    """``Gamma(x)`` from the C library's ``tgamma`` (fallback ``math.gamma``, see the module doc)."""
    return float(_load()[0](float(x)))


def tgamma_source() -> str:
    """Which Gamma :func:`tgamma` calls: the libm's name (e.g. ``libm.so.6``) or the fallback."""
    return _load()[1]
