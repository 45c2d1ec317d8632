"""MAVLink telemetry logs (``.tlog``): write them crash-safe, read them back.

Format (what pymavlink's ``mavlogdump``, MAVExplorer and MAVProxy read): a sequence of records,
each an 8-byte big-endian unsigned timestamp in microseconds since the Unix epoch followed by one
raw MAVLink packet (MAVLink 1 or 2, signed or not). There is no file header.

:class:`TlogWriter` appends each record with a single ``os.write`` on an unbuffered file
descriptor opened ``O_APPEND`` (:meth:`TlogWriter.write_many`: the records of one datagram in one
``os.write``): no user-space buffer exists, so a process killed with SIGKILL loses at most the
write in progress, and the file always parses up to its last complete record. :func:`read_tlog` returns the complete records and how many trailing bytes were left (a
torn last record, or bytes that are not MAVLink).

A write that fails (ENOSPC, EROFS, EIO...) or comes back short (a nearly full disk) is undone:
the file is truncated back to the end of the last whole record, closed, and
:class:`~fomuav_link.errors.OutputError` names the path; later writes are refused the same way.
So even a full disk leaves a log that parses to its last record.

The timestamp clock is the caller's: the SITL vehicles use a fixed epoch plus simulated time in
lockstep (:data:`LOCKSTEP_EPOCH_US`, reproducible logs) and the wall clock in real time. MAVProxy
stores its link number in the two low bits of the timestamp; we leave them as they are.
"""

from __future__ import annotations

import errno
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import OutputError, TransportError
from .mavlink_codec import frame_length

__all__ = ["LOCKSTEP_EPOCH_US", "TlogWriter", "TlogRecord", "TlogContents", "read_tlog"]

#: 2020-01-01T00:00:00Z in microseconds: the t = 0 of lockstep logs.
LOCKSTEP_EPOCH_US = 1_577_836_800_000_000

_TS = struct.Struct(">Q")


class TlogWriter:
    """Append-only ``.tlog`` writer; one ``os.write`` per record, nothing buffered.

    ``TlogWriter(path)`` does no I/O; :meth:`open` creates (truncates) the file. Use as a context
    manager or call :meth:`close`. ``records`` counts what was written.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._fd: int | None = None
        self.records = 0
        self.size = 0  # bytes of whole records written
        #: the write failure that closed this log (OutputError), or None
        self.error: OutputError | None = None

    def open(self) -> TlogWriter:
        """Create the file (truncating an old one) and its parent directory."""
        if self._fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
            except OSError as exc:
                raise OutputError(self.path, exc) from None
            self.size = 0
        return self

    @property
    def is_open(self) -> bool:
        return self._fd is not None

    def write(self, t_us: int, packet: bytes) -> None:
        """Append one record: ``t_us`` (int, microseconds since the Unix epoch) and ``packet``."""
        self._append(_TS.pack(t_us) + packet, 1)

    def write_many(self, t_us: int, packets) -> None:
        """Append one record per packet, all stamped ``t_us``, in a single ``os.write`` (a regular
        file write completes or does not start, so a kill cannot tear it)."""
        stamp = _TS.pack(t_us)
        self._append(b"".join(stamp + p for p in packets), len(packets))

    def _append(self, buf: bytes, n_records: int) -> None:
        if self._fd is None:
            raise self.error or TransportError(f"tlog {self.path} is not open")
        try:
            written = os.write(self._fd, buf)
        except OSError as exc:
            self._fail(exc)
        if written != len(buf):  # a short write: the disk filled up under us
            self._fail(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
        self.size += written
        self.records += n_records

    def _fail(self, exc: OSError):
        """Cut the file back to its last whole record, close it, raise (and keep) OutputError."""
        fd, self._fd = self._fd, None
        try:
            os.ftruncate(fd, self.size)
        except OSError:
            pass  # read-only or gone: nothing of the failed write can be there to cut
        finally:
            os.close(fd)
        self.error = OutputError(self.path, exc)
        raise self.error from None

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)

    def __enter__(self) -> TlogWriter:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class TlogRecord:
    """One record: ``t_us`` microseconds since the Unix epoch and the raw ``packet`` bytes."""

    t_us: int
    packet: bytes


@dataclass(frozen=True)
class TlogContents:
    """What :func:`read_tlog` found: the complete ``records`` in file order and the number of
    ``trailing_bytes`` after the last complete one (0 for a cleanly closed log)."""

    records: tuple[TlogRecord, ...]
    trailing_bytes: int


def read_tlog(path: str | os.PathLike) -> TlogContents:
    """Read a ``.tlog`` up to its last complete record (packet lengths from the MAVLink headers;
    CRCs are not checked here)."""
    data = Path(path).read_bytes()
    records = []
    i, n = 0, len(data)
    while n - i >= 8:
        length = frame_length(data, i + 8)
        if length is None or i + 8 + length > n:
            break
        records.append(TlogRecord(_TS.unpack_from(data, i)[0], data[i + 8 : i + 8 + length]))
        i += 8 + length
    return TlogContents(tuple(records), n - i)
