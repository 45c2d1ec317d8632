"""Argument and sample validation shared by the operators and steppers (private).

Bad input of every kind raises :class:`~fomuav_link.errors.ConfigError` (a
ValueError) whose message names the argument: orders out of range, bad steps,
wrong shapes and non-finite (NaN/Inf) samples alike.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError


def check_order(order: object, name: str, upper_inclusive: bool, lower_inclusive: bool = False) -> float:
    """``order`` as a float in (0, 1), (0, 1], [0, 1) or [0, 1]."""
    ok = isinstance(order, (int, float, np.floating)) and not isinstance(order, bool) and math.isfinite(order)
    if ok:
        ok = 0.0 < order < 1.0 or (upper_inclusive and order == 1.0) or (lower_inclusive and order == 0.0)
    if not ok:
        rng = ("[0, " if lower_inclusive else "(0, ") + ("1]" if upper_inclusive else "1)")
        raise ConfigError(f"{name} must be a number in {rng}, got {order!r}")
    return float(order)


def check_dt(dt: object, name: str = "dt") -> float:
    """``dt`` as a finite float > 0."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not math.isfinite(dt) or dt <= 0:
        raise ConfigError(f"{name} must be a finite number > 0 (s), got {dt!r}")
    return float(dt)


def check_shape(shape: object, name: str = "shape") -> tuple:
    """A sample shape: an int or a tuple of non-negative ints."""
    if isinstance(shape, (int, np.integer)) and not isinstance(shape, bool):
        shape = (int(shape),)
    if not isinstance(shape, tuple) or not all(
        isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in shape
    ):
        raise ConfigError(f"{name} must be a tuple of non-negative ints, got {shape!r}")
    return tuple(int(s) for s in shape)


def check_sample(x: object, shape: tuple, name: str) -> np.ndarray:
    """``x`` as a float array of exactly ``shape``, all finite (a copy)."""
    a = as_sample(x, shape, name)
    if not np.isfinite(a).all():
        raise ConfigError(f"{name} contains NaN or Inf")
    return a


def as_sample(x: object, shape: tuple, name: str) -> np.ndarray:
    """``x`` as a float array of exactly ``shape`` (a copy), finiteness NOT checked.

    The hot paths check their output once instead (:func:`all_finite`; a NaN/Inf sample makes
    the output non-finite) and only then name the offending sample with :func:`check_sample`.
    """
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a numeric array of shape {shape}, got {type(x).__name__}") from None
    if a.shape != shape:
        raise ConfigError(f"{name} has shape {a.shape}, expected {shape}")
    return a


def all_finite(a: np.ndarray) -> bool:
    """True iff every entry of ``a`` is finite. Fast path: the sum of squares (one BLAS dot) is
    finite; it is not when an entry is NaN/Inf or |entry| > ~1e154, then the exact check decides."""
    f = a.reshape(-1)
    return math.isfinite(f.dot(f)) or bool(np.isfinite(f).all())
