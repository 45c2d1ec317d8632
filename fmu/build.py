"""Build the plant FMU: compile ``sources/`` with the system C compiler and pack the .fmu.

``build_fmu(out, variant, fmi)`` compiles the C sources in ``fmu/sources`` against
the FMI 2.0 headers that fmpy ships (``fmpy/c-code``) into
``binaries/linux64/<modelIdentifier>.so`` (FMI 3.0: the fmi3 layer too, into
``binaries/x86_64-linux/``) and zips it with ``sources/`` and a
freshly rendered ``modelDescription.xml``. ``cached_fmu(variant)`` builds once
into a cache keyed by a hash of the sources, the variant and the compiler
(``$FOMUAV_CACHE`` or ``~/.cache/fomuav-link``), so commands and tests that need
the FMU never depend on a committed binary.

The FMU's sources are ``fmu/sources`` plus the fractional kernel
``fomuav_link/fractional/csrc/fomuav_frac.[ch]`` -- the same file the Python plant and operators
run through ctypes, so the FMU's memory and physics are the Python plant's by construction.

Compiler, flags and cache are the one rule of :mod:`fomuav_link._cbuild` (``-O2
-ffp-contract=off``: no fused multiply-add; ``-std=c99 -Wall -Wextra``), plus
``-fvisibility=hidden`` (only the fmi2 functions are exported).
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

from fomuav_link import _cbuild
from fomuav_link.errors import ConfigError, FMUError
from fomuav_link.fractional._ckernel import CSRC as KERNEL_DIR
from fomuav_link.fractional._ckernel import SOURCES as KERNEL_SOURCES
from fomuav_link.fractional._ckernel import check_constants_header

from .variables import VARIANTS, Variant, render_header, render_model_description, render_model_description3

__all__ = [
    "SOURCES_DIR",
    "CFLAGS",
    "source_files",
    "fmi_headers_dir",
    "find_compiler",
    "platform_dir",
    "guid_of",
    "build_fmu",
    "cached_fmu",
    "cache_dir",
]

SOURCES_DIR = Path(__file__).parent / "sources"
CFLAGS = (*_cbuild.CFLAGS, "-fvisibility=hidden")


def source_files() -> tuple[Path, ...]:
    """The C sources and headers packed into the FMU (sorted by name): ``fmu/sources`` and the
    shared fractional kernel."""
    own = [p for p in SOURCES_DIR.iterdir() if p.suffix in (".c", ".h")]
    return tuple(sorted([*own, *KERNEL_SOURCES], key=lambda p: p.name))


def fmi_headers_dir() -> Path:
    """fmpy's FMI 2.0 headers (``fmi2Functions.h`` ...)."""
    try:
        import fmpy
    except ImportError:  # pragma: no cover - fmpy is a dependency
        raise FMUError("fmpy is not installed: it provides the FMI 2.0 headers (pip install fmpy)") from None
    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise FMUError(f"fmpy's FMI headers are missing: no fmi2Functions.h in {d}")
    return d


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, else ``gcc`` (FMUError naming what is missing)."""
    path = _cbuild.which_compiler()
    if path is None:
        raise FMUError(
            f"no C compiler found (looked for {', '.join(_cbuild.compiler_candidates())} on PATH): install gcc "
            "(e.g. apt-get install gcc) or set CC to build the plant FMU"
        )
    return path


def platform_dir(fmi: int = 2) -> str:
    """The platform folder of this machine: FMI 2.0 ``linux64``, ``darwin64``, ``win64``; FMI 3.0
    the platform tuple (``x86_64-linux`` ...)."""
    if fmi == 3:
        import fmpy

        return fmpy.platform_tuple
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = platform.system()
    if system == "Linux":
        return f"linux{bits}"
    if system == "Darwin":
        return f"darwin{bits}"
    if system == "Windows":
        return f"win{bits}"
    raise FMUError(f"unsupported platform {system!r} for building the FMU")


def _check_header_in_sync() -> None:
    stale = check_constants_header()
    if stale:
        raise FMUError(stale)
    header = (SOURCES_DIR / "variables.h").read_text()
    if header != render_header():
        raise FMUError(
            "fmu/sources/variables.h is out of date with fmu/variables.py; regenerate it with "
            "`python -c \"from fomuav_link.fmu.variables import render_header; print(render_header(), end='')\" > fmu/sources/variables.h`"
        )


FMI_VERSIONS = (2, 3)
_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
    + ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
_WRAPPER = {2: "fmi2_cs.c", 3: "fmi3_cs.c"}  # the FMI 3.0 layer calls the FMI 2.0 one


def _fmi(fmi: int) -> int:
    if fmi not in FMI_VERSIONS:
        raise ConfigError(f"--fmi: must be 2 or 3, got {fmi!r}")
    return fmi


def _c_sources(fmi: int) -> tuple[Path, ...]:
    """The .c files compiled for an FMI version (FMI 2.0 without the FMI 3.0 layer)."""
    return tuple(p for p in source_files() if p.suffix == ".c" and (fmi == 3 or p.name != _WRAPPER[3]))


def _digest(variant: Variant, compiler: str, fmi: int = 2) -> str:
    h = hashlib.sha256()
    for p in source_files():
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update((Path(__file__).parent / "variables.py").read_bytes())
    h.update(repr((variant, CFLAGS, compiler, platform_dir(fmi))).encode())
    for name in _HEADERS[fmi]:
        h.update((fmi_headers_dir() / name).read_bytes())
    return h.hexdigest()


def guid_of(variant: Variant, digest: str) -> str:
    """A deterministic guid for a build (a UUID from the build digest)."""
    return "{" + str(uuid.UUID(hex=hashlib.sha256((variant.model_identifier + digest).encode()).hexdigest()[:32])) + "}"


def _variant(variant: str | Variant) -> Variant:
    if isinstance(variant, Variant):
        return variant
    try:
        return VARIANTS[variant]
    except KeyError:
        raise ConfigError(f"variant: unknown FMU variant {variant!r} (known: {', '.join(VARIANTS)})") from None


def build_fmu(out: str | Path, variant: str | Variant = "fractional", fmi: int = 2) -> Path:
    """Compile and pack the FMU of ``variant`` to ``out`` (a .fmu path), FMI ``fmi`` (2 or 3:
    the FMI 3.0 layer ``fmi3_cs.c`` over the FMI 2.0 code, whose symbols stay hidden). Returns
    ``out``.

    Raises FMUError when the compiler or the headers are missing or compilation fails
    (with the compiler's output)."""
    var = _variant(variant)
    fmi = _fmi(fmi)
    _check_header_in_sync()
    compiler = find_compiler()
    headers = fmi_headers_dir()
    digest = _digest(var, compiler, fmi)
    guid = guid_of(var, digest)
    out = Path(out)
    sources = source_files()
    with tempfile.TemporaryDirectory(prefix="fomuav-fmu-") as tmp:
        so = Path(tmp) / f"{var.model_identifier}.so"
        flags = ["-fvisibility=hidden", f"-I{headers}", f"-I{SOURCES_DIR}", f"-I{KERNEL_DIR}"]
        flags += [f'-DFOMUAV_GUID="{guid}"', *(f"-D{d}" for d in var.defines)]
        if fmi == 3:  # export the fmi3 functions only
            script = Path(tmp) / "exports.map"
            script.write_text("{ global: fmi3*; local: *; };\n")
            flags.append(f"-Wl,--version-script={script}")
        try:
            _cbuild.compile_shared(compiler, list(_c_sources(fmi)), so, flags)
        except _cbuild.CompileFailed as exc:
            raise FMUError(f"the FMU: {exc}") from None
        names = tuple(p.name for p in _c_sources(fmi))
        xml = render_model_description(var, guid, names) if fmi == 2 else render_model_description3(var, guid)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + f".{os.getpid()}.part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            zf.write(so, f"binaries/{platform_dir(fmi)}/{var.model_identifier}.so")
            for p in sources:
                zf.write(p, f"sources/{p.name}")
        os.replace(partial, out)  # atomic: concurrent builders never see half a zip
    return out


def cache_dir() -> Path:
    """Where built FMUs are cached (:func:`fomuav_link._cbuild.cache_dir`)."""
    return _cbuild.cache_dir()


def cached_fmu(variant: str | Variant = "fractional", fmi: int = 2) -> Path:
    """The FMU of ``variant`` (FMI ``fmi``), built on first use into :func:`cache_dir` (keyed by
    a hash of the sources, the variant, the FMI version and the compiler)."""
    var = _variant(variant)
    digest = _digest(var, find_compiler(), _fmi(fmi))
    path = cache_dir() / f"{var.model_identifier}{'' if fmi == 2 else '-fmi3'}-{digest[:16]}.fmu"
    if not path.is_file():
        build_fmu(path, var, fmi)
    return path
