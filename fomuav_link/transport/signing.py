"""MAVLink 2 signing keys: parse, create, hand over through a private file.

``fomuav run`` signs every vehicle link with a fresh random key per run (unless the scenario sets
``sitl.insecure`` or ``--insecure`` is given): the launcher writes it to a file only its user can
read (mode 0600, created exclusively), passes the path to the vehicle and controller processes
(``--signing-key-file``), and removes the file as soon as every process has started. The key
never appears on a command line (``ps`` shows those to everyone) nor in the run directory's
scenario files.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from ..errors import ConfigError

__all__ = ["KEY_BYTES", "new_key", "parse_key_hex", "write_key_file", "read_key_file"]

KEY_BYTES = 32


def new_key() -> bytes:
    """A fresh random 32-byte signing key (``secrets``)."""
    return secrets.token_bytes(KEY_BYTES)


def parse_key_hex(text: str, field: str) -> bytes:
    """64 hex digits -> 32 bytes; ConfigError naming ``field`` otherwise."""
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise ConfigError(f"{field}: must be hex digits") from None
    if len(key) != KEY_BYTES:
        raise ConfigError(f"{field}: must be {KEY_BYTES} bytes ({2 * KEY_BYTES} hex digits), got {len(key)} bytes")
    return key


def write_key_file(path: str | os.PathLike, key: bytes) -> Path:
    """Create ``path`` (must not exist) readable only by its owner, holding ``key`` as hex."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.write(fd, key.hex().encode() + b"\n")
    finally:
        os.close(fd)
    return path


def read_key_file(path: str | os.PathLike, field: str = "--signing-key-file") -> bytes:
    """The key in ``path`` (hex, as :func:`write_key_file` writes it); ConfigError naming ``field``."""
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{field}: cannot read {path}: {exc}") from None
    return parse_key_hex(text, field)
