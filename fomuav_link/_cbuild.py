"""Compiling C sources at first use: the compiler, the flags, the cache (private).

The one rule for every piece of C this project compiles on the user's machine (the plant FMU,
``fmu/build.py``; the fractional kernel, ``fractional/_ckernel.py``):

- the compiler is ``$CC``, else ``cc``, else ``gcc`` on ``PATH`` (:func:`which_compiler`);
- flags :data:`CFLAGS`: ``-std=c99 -O2 -ffp-contract=off`` (no fused multiply-add: the C code
  repeats the numpy reference's floating-point operations), ``-fPIC -Wall -Wextra``; a source
  that compiles with warnings is refused;
- builds are cached in :func:`cache_dir` (``$FOMUAV_CACHE`` or ``~/.cache/fomuav-link``) under a
  name carrying a hash of the sources and the flags (:func:`digest`), written atomically
  (concurrent first uses never see half a file).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path

__all__ = ["CFLAGS", "which_compiler", "cache_dir", "digest", "compile_shared", "CompileFailed"]

CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-Wall", "-Wextra")


class CompileFailed(RuntimeError):
    """The compiler could not be run, failed, or warned (the message has its output).

    Internal: callers turn it into their own error (FMUError) or into the numpy fallback."""


def which_compiler() -> str | None:
    """The C compiler's path (``$CC``, else ``cc``, else ``gcc``), or None when none is found."""
    candidates = compiler_candidates()
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    return None


def compiler_candidates() -> list[str]:
    """The names :func:`which_compiler` looks for, in order."""
    return [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc"]


def cache_dir() -> Path:
    """Where builds are cached: ``$FOMUAV_CACHE`` or ``~/.cache/fomuav-link``."""
    env = os.environ.get("FOMUAV_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "fomuav-link"


def digest(files: Iterable[Path], *extra: object) -> str:
    """SHA-256 over the files' names and bytes and ``repr(extra)`` (hex)."""
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(repr(extra).encode())
    return h.hexdigest()


def compile_shared(compiler: str, sources: Sequence[Path], out: Path, flags: Sequence[str] = ()) -> Path:
    """Compile ``sources`` into the shared library ``out`` (atomically) with :data:`CFLAGS`,
    ``flags`` and ``-lm``. Raises :class:`CompileFailed` with the compiler's output."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + f".{os.getpid()}.part")
    cmd = [compiler, *CFLAGS, *flags, "-shared", *(str(s) for s in sources), "-o", str(partial), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompileFailed(f"cannot run the C compiler {compiler}: {exc}") from None
    if proc.returncode != 0:
        partial.unlink(missing_ok=True)
        raise CompileFailed(f"compiling failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
    if proc.stderr.strip():
        partial.unlink(missing_ok=True)
        raise CompileFailed(f"the sources compile with warnings (fix them):\n{proc.stderr.strip()}")
    os.replace(partial, out)
    return out
