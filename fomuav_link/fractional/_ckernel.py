"""The compiled fractional memory kernel (``csrc/fomuav_frac.c``), loaded with ctypes (private).

``csrc/fomuav_frac.c`` is the one C implementation of the history arithmetic of
:mod:`fomuav_link.fractional.memory` (the SOE near window, its modes and the full-memory sum),
on the numpy reference's own buffers; the plant FMU compiles the same file
(``fmu/sources/rl_integral.c`` calls it). :func:`kernel` builds it on first use with the rule of
:mod:`fomuav_link._cbuild` (system compiler, ``-ffp-contract=off``, cached by a hash of the
sources under the cache dir) and returns it, or None: then every operator runs the numpy
reference, and the reason is logged once, as a warning, at first use.

``FOMUAV_KERNEL`` selects: ``auto`` (default: C when it builds and loads, else numpy with the
warning), ``numpy`` (the reference, logged once at INFO), ``c`` (C or a ConfigError saying why
not). The C results are bit-identical to numpy's (``tests/fractional/test_fractional_ckernel.py``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import os
import platform
from collections.abc import Iterator
from pathlib import Path

from .._cbuild import CFLAGS, CompileFailed, cache_dir, compile_shared, compiler_candidates, digest, which_compiler
from ..errors import ConfigError

__all__ = [
    "Kernel",
    "FkSoe",
    "FkVehicle",
    "FkLaw",
    "MAX_TERMS",
    "MAX_PAYLOAD",
    "kernel",
    "kernel_status",
    "numpy_reference",
    "SOURCES",
    "KERNEL_ENV",
]

CSRC = Path(__file__).parent / "csrc"
CONSTANTS_HEADER = CSRC / "fomuav_frac_constants.h"
SOURCES = (CSRC / "fomuav_frac.c", CSRC / "fomuav_frac.h", CONSTANTS_HEADER)
KERNEL_ENV = "FOMUAV_KERNEL"
_VERSION = 2
_log = logging.getLogger("fomuav_link.kernel")

_p = ctypes.c_void_p
_i64 = ctypes.c_int64
_d = ctypes.c_double


class FkSoe(ctypes.Structure):
    """``FkSoe`` of fomuav_frac.h: dimensions and pointers into an SOEHistory's arrays."""

    _fields_ = [
        ("M", _i64),
        ("C", _i64),
        ("P", _i64),
        ("L", _i64),
        ("R", _i64),
        ("buf", _p),
        ("H", _p),
        ("W", _p),
        ("F", _p),
        ("E", _p),
        ("state", _p),
    ]


MAX_TERMS = 4  # FK_MAX_TERMS of the C record: sinusoid terms per signal axis
MAX_PAYLOAD = 8  # FK_MAX_PAYLOAD: payload breakpoints per vehicle
_T = _d * MAX_TERMS


class FkVehicle(ctypes.Structure):
    """``FkVehicle`` of fomuav_frac.h: one vehicle of the plant (actuator, signals, payload)."""

    _fields_ = [
        ("eff", _d * 3),
        ("lower", _d * 3),
        ("upper", _d * 3),
        ("m_u", _d),
        ("n_terms", (_i64 * 3) * 2),
        ("amp", (_T * 3) * 2),
        ("omega", (_T * 3) * 2),
        ("phase", (_T * 3) * 2),
        ("is_cos", ((_i64 * MAX_TERMS) * 3) * 2),
        ("n_payload", _i64),
        ("pay_t", _d * MAX_PAYLOAD),
        ("pay_mass", _d * MAX_PAYLOAD),
        ("pay_ramp", _d * MAX_PAYLOAD),
    ]


class FkLaw(ctypes.Structure):
    """``FkLaw`` of fomuav_frac.h: the containment law's gains, flags and state pointers."""

    _fields_ = [
        ("n", _i64),
        ("C", _i64),
        ("with_velocity", _i64),
        ("boundary", _i64),
        ("adapt_mass", _i64),
        ("project", _i64),
        *((name, _d) for name in "l1 l2 rho k1 k2 phi g span inv_w2 nn_coef mass_coef lower upper".split()),
        ("surf", _p),
        ("s_w0a", _d),
        ("s_w0b", _d),
        ("last_e", _p),
        ("wts", _p),
        ("w_w0a", _d),
        ("w_w0b", _d),
        ("w0", _p),
        ("w", _p),
        ("centres", _p),
        ("mass", _p),
        ("m_w0a", _d),
        ("m_w0b", _d),
        ("m0", _p),
        ("m", _p),
        ("scratch", _p),
    ]


class Kernel:
    """The loaded library: its functions with their C signatures (see fomuav_frac.h)."""

    def __init__(self, lib: ctypes.CDLL, path: Path):
        self.path = path
        self.lib = lib
        sig = {
            "fk_version": (_i64, []),
            "fk_soe_lagged": (None, [_p, _i64, _p]),
            "fk_soe_slot": (_p, [_p]),
            "fk_soe_commit": (None, [_p]),
            "fk_rl_step": (ctypes.c_int, [_p, _d, _d, _p, _p, _p]),
            "fk_l1_step": (ctypes.c_int, [_p, _d, _p, _p, _p]),
            "fk_cascade_soe": (None, [_p, _i64, _d, _d, _p, _p, _p, _p, _p, _p]),
            "fk_pairwise_sum": (_d, [_p, _i64]),
            "fk_plant_acc": (None, [_p, _i64, _d, _p, _i64, _i64, _d, _p, _p, _p, _p]),
            "fk_sizeof_vehicle": (_i64, []),
            "fk_sizeof_law": (_i64, []),
            "fk_law_step": (ctypes.c_int, [_p] * 11),
            "fk_full_lagged": (None, [_i64, _i64, _i64, _p, _i64, _i64, _i64, _p, _p, _p, _p]),
        }
        for name, (res, args) in sig.items():
            fn = getattr(lib, name)
            fn.restype = res
            fn.argtypes = args
            setattr(self, name[3:], fn)  # fk_rl_step -> self.rl_step


def render_constants_header() -> str:
    """``csrc/fomuav_frac_constants.h``: the numerics' constants that C code needs, from their one
    definition in Python (soe.N_NEAR, kernels' series lengths, memory._SPARE, the C record's
    limits). Committed; the builds refuse a stale copy and a test checks it."""
    from . import kernels, memory, soe

    rows = [
        ("FK_N_NEAR", soe.N_NEAR, "soe.py N_NEAR: near-field steps treated exactly"),
        ("FK_SERIES_FROM", kernels._SERIES_FROM, "kernels.py _SERIES_FROM: lags from which weights use the series"),
        ("FK_SERIES_TERMS", kernels._SERIES_TERMS, "kernels.py _SERIES_TERMS: highest power of 1/m kept"),
        ("FK_PHI_TERMS", kernels._PHI_TERMS, "kernels.py _PHI_TERMS: terms of the phi series"),
        ("FK_PHI_SERIES_BELOW", repr(float(kernels._PHI_SERIES_BELOW)), "kernels.py _PHI_SERIES_BELOW"),
        ("FK_SOE_SPARE", memory._SPARE, "memory.py _SPARE: free record slots below the near window"),
        ("FK_MAX_TERMS", MAX_TERMS, "_ckernel.py MAX_TERMS: sinusoid terms per signal axis"),
        ("FK_MAX_PAYLOAD", MAX_PAYLOAD, "_ckernel.py MAX_PAYLOAD: payload breakpoints per vehicle"),
    ]
    lines = [
        "/* Generated from fomuav_link/fractional by _ckernel.render_constants_header(): do not edit. */",
        "#ifndef FOMUAV_FRAC_CONSTANTS_H",
        "#define FOMUAV_FRAC_CONSTANTS_H",
        "",
        *(f"#define {name} {value} /* {doc} */" for name, value, doc in rows),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def check_constants_header() -> str | None:
    """None if the committed constants header is current, else what to run."""
    if CONSTANTS_HEADER.read_text() == render_constants_header():
        return None
    return (
        f"{CONSTANTS_HEADER} is out of date with fomuav_link/fractional; regenerate it with "
        '`python -c "from fomuav_link.fractional._ckernel import render_constants_header as r; '
        "print(r(), end='')\" > fomuav_link/fractional/csrc/fomuav_frac_constants.h`"
    )


def _library_path() -> Path:
    key = digest(SOURCES, CFLAGS, platform.machine(), platform.system())
    return cache_dir() / f"fomuav_frac-{key[:16]}.so"


def _build() -> tuple[Kernel | None, str]:
    stale = check_constants_header()
    if stale:
        return None, stale
    path = _library_path()
    if not path.is_file():
        compiler = which_compiler()
        if compiler is None:
            return None, (
                f"no C compiler found (looked for {', '.join(compiler_candidates())} on PATH) and no cached "
                f"build at {path}"
            )
        try:
            compile_shared(compiler, [SOURCES[0]], path, [f"-I{CSRC}"])
        except CompileFailed as exc:
            return None, f"the C kernel did not build: {exc}"
    try:
        k = Kernel(ctypes.CDLL(str(path)), path)
    except (OSError, AttributeError) as exc:
        return None, f"the C kernel {path} did not load: {exc}"
    if (
        k.version() != _VERSION
        or k.sizeof_vehicle() != ctypes.sizeof(FkVehicle)
        or k.sizeof_law() != ctypes.sizeof(FkLaw)
    ):
        return None, f"the C kernel {path} does not match this Python code (version {k.version()}, expected {_VERSION})"
    return k, f"C kernel {path}"


@functools.lru_cache(maxsize=1)
def _load() -> tuple[Kernel | None, str]:
    mode = os.environ.get(KERNEL_ENV, "auto").strip().lower() or "auto"
    if mode not in ("auto", "c", "numpy"):
        raise ConfigError(f"{KERNEL_ENV}: must be auto, c or numpy, got {mode!r}")
    if mode == "numpy":
        _log.info("fractional kernels: numpy reference (%s=numpy)", KERNEL_ENV)
        return None, f"numpy reference ({KERNEL_ENV}=numpy)"
    k, why = _build()
    if k is None:
        if mode == "c":
            raise ConfigError(f"{KERNEL_ENV}=c but {why}")
        _log.warning("fractional kernels: running the numpy reference path (slower): %s", why)
        return None, f"numpy reference: {why}"
    return k, why


_reference_depth = [0]  # > 0 inside numpy_reference()


def kernel() -> Kernel | None:
    """The compiled kernel, or None (numpy reference; the reason is logged once)."""
    if _reference_depth[0]:
        return None
    return _load()[0]


@contextlib.contextmanager
def numpy_reference() -> Iterator[None]:
    """Within this block, operators that take their first step run the numpy reference (tests and
    benchmarks compare the two implementations side by side; an operator keeps the implementation
    it started with)."""
    _reference_depth[0] += 1
    try:
        yield
    finally:
        _reference_depth[0] -= 1


def kernel_status() -> str:
    """Which implementation runs and why: ``"C kernel <path>"`` or ``"numpy reference: <reason>"``."""
    return _load()[1]
