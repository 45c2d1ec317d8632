"""``baseline``: ftag without payload adaptation and without the NN term.

The mass estimate stays at ``m_hat0`` and ``W_hat^T Phi = 0``; everything
else (corrected error, surface with ev, switching, gains) is ftag's. This is
the article's "without adaptive payload estimation" comparison (Table 2).
"""

from __future__ import annotations

from .law import LawVariant

__all__ = ["BASELINE"]

BASELINE = LawVariant(
    name="baseline",
    leader_sign=+1,
    velocity_in_surface=True,
    adapt_mass=False,
    mass_sign=-1.0,
    mass_projection=True,
    use_nn=False,
    nn_sign=+1.0,
)
