"""Writing a run's output so that a full disk or a read-only file system fails cleanly.

Every file a process of a run writes in one piece (npz logs, JSON summaries) goes through
:func:`atomic_write`: a hidden temporary file in the same directory, then ``os.replace``; on any
``OSError`` (ENOSPC, EROFS, EDQUOT, EIO...) the temporary file is removed and an
:class:`~fomuav_link.errors.OutputError` naming the final path is raised, so a failed write leaves
the old file (or none), never a torn one nor a ``.tmp``. Append-only logs (``.tlog``) are
handled by :class:`~fomuav_link.transport.tlog.TlogWriter` (truncated back to the last whole record).

A process that cannot write its output exits with :data:`EX_IOERR` (74, as in BSD's sysexits.h),
so that ``fomuav run`` can tell an output failure from a crash even when the process's own log
could not be written either, and ends the run with status ``io_error``.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from ..errors import OutputError

__all__ = ["EX_IOERR", "IO_ERRNOS", "atomic_write", "write_text", "is_output_failure", "describe_filesystem"]

EX_IOERR = 74
#: errnos that mean "the output cannot be written", not "a bug"
IO_ERRNOS = frozenset((errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EACCES, errno.EPERM))


def is_output_failure(exc: BaseException) -> bool:
    """Whether ``exc`` is an output failure (OutputError, or an OSError with one of :data:`IO_ERRNOS`)."""
    return isinstance(exc, OutputError) or (isinstance(exc, OSError) and exc.errno in IO_ERRNOS)


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` with ``write(fh)`` through a temporary file and ``os.replace`` (see the
    module docstring); raises OutputError naming ``path``, with no temporary file left."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise OutputError(path, exc) from None
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """:func:`atomic_write` of UTF-8 ``text``."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))


def describe_filesystem(path: str | os.PathLike) -> str:
    """What is wrong with writing under ``path``, as the operating system would say it
    (``[Errno 30] Read-only file system``, ``[Errno 28] No space left on device``), or its free
    space when nothing obvious is."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        st = os.statvfs(p)
    except OSError as exc:
        return f"[Errno {exc.errno}] {exc.strerror}"
    if st.f_flag & os.ST_RDONLY:
        return f"[Errno {errno.EROFS}] {os.strerror(errno.EROFS)}"
    free = st.f_bavail * st.f_frsize
    if free < 64 * 1024:
        return f"[Errno {errno.ENOSPC}] {os.strerror(errno.ENOSPC)} ({free} bytes free)"
    return f"{free / 1e6:.1f} MB free"
