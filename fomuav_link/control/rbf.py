"""Gaussian radial basis functions over the normalised containment errors.

The article approximates the lumped uncertainty by ``W^T Phi(.)`` without
giving the basis (SPEC section 3.8). Here:

    z        = [e, ev] / span                               (n, 6), dimensionless
    Phi_c(z) = exp(-||z - c_c||^2 / width^2),  c = 0..C-1   (n, C), libm's exp
    nn       = W^T Phi:   nn[:, j] = sum_c W[:, c, j] Phi[:, c]   (n, 3), N

The weights are kept transposed, ``Wt`` of shape (n, 3, C) (``Wt[:, j, c] =
W[:, c, j]``), so that the sum over centres runs along the last, contiguous axis.

Centres are placed deterministically: ``c_0`` is the origin (where the
closed loop lives once contained) and ``c_1..c_{C-1}`` are the points
``1..C-1`` of the Halton sequence in bases (2, 3, 5, 7, 11, 13), mapped from
[0, 1]^6 to [-1, 1]^6 by ``2 h - 1``. The Halton sequence is a
low-discrepancy set: the centres spread evenly over the cube for any C, and
the set for C is a prefix of the set for C + 1.

Arithmetic is shape independent: distances and ``W^T Phi`` are reductions
along the last (contiguous, fixed-length) axis only, so a vehicle computed
alone or in a batch gives bit-identical numbers.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..fractional.kernels import exp_libm

__all__ = ["halton_centres", "RBFBasis"]

_PRIMES = (2, 3, 5, 7, 11, 13)


def _radical_inverse(index: int, base: int) -> float:
    """Van der Corput radical inverse of ``index`` in ``base`` (exact digit expansion)."""
    inv, f = 0.0, 1.0 / base
    while index > 0:
        index, digit = divmod(index, base)
        inv += digit * f
        f /= base
    return inv


def halton_centres(count: int, dim: int = 6) -> np.ndarray:
    """``count`` centres in [-1, 1]^dim: the origin, then Halton points 1..count-1. Shape (count, dim)."""
    if count < 1:
        raise ConfigError(f"count: need at least one centre, got {count}")
    if not 1 <= dim <= len(_PRIMES):
        raise ConfigError(f"dim: must lie in 1..{len(_PRIMES)}, got {dim}")
    out = np.zeros((count, dim))
    for c in range(1, count):
        out[c] = [2.0 * _radical_inverse(c, _PRIMES[d]) - 1.0 for d in range(dim)]
    return out


class RBFBasis:
    """Gaussian RBF basis over ``z = [e, ev] / span``.

    Args:
        centres: number of basis functions C (>= 1).
        width: Gaussian width in units of z (> 0).
        span: normalisation of the errors, m (and m/s^a for ev) (> 0).
    """

    def __init__(self, centres: int, width: float, span: float):
        if width <= 0:
            raise ConfigError(f"width: must be > 0, got {width}")
        if span <= 0:
            raise ConfigError(f"span: must be > 0, got {span}")
        self.centres = halton_centres(centres, 6)  # (C, 6)
        self.width = float(width)
        self.span = float(span)
        self._inv_w2 = 1.0 / (self.width * self.width)

    @property
    def inv_width2(self) -> float:
        """``1 / width^2``, the factor of the exponent."""
        return self._inv_w2

    @property
    def size(self) -> int:
        """Number of basis functions C."""
        return self.centres.shape[0]

    def __call__(self, e: np.ndarray, ev: np.ndarray) -> np.ndarray:
        """Phi (n, C) for containment errors ``e`` (n, 3) m and ``ev`` (n, 3) m/s^a."""
        z = np.concatenate((e, ev), axis=-1) / self.span  # (n, 6)
        d = z[:, None, :] - self.centres[None, :, :]  # (n, C, 6)
        d2 = np.sum(d * d, axis=-1)  # last-axis reduction, fixed length 6
        return exp_libm(-d2 * self._inv_w2)  # libm's exp, as the law's C kernel's

    @staticmethod
    def combine(wt: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``W^T Phi`` per vehicle: transposed weights wt (n, 3, C), phi (n, C) -> (n, 3)."""
        return np.sum(wt * phi[:, None, :], axis=-1)  # last-axis reduction, fixed length C

    @staticmethod
    def outer(s: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``(Phi s^T)^T`` per vehicle in the transposed layout: s (n, 3), phi (n, C) -> (n, 3, C)."""
        return s[:, :, None] * phi[:, None, :]
