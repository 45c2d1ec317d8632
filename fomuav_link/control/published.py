"""``published``: the law exactly as printed in the article (for comparison only).

- (2.6): ``e_i = sum_j a_ij (x_i - x_j(t - tau)) - sum_k b_ik (x_i - x_k(t - tau))``
  (minus on the leader term: ``leader_sign = -1``);
- (3.1): ``s = D^(a-1) e + l1 e + l2 sig(e)^rho`` (no ev: relative degree two);
- (3.2): ``u_c = -m_hat (k1 s + k2 sgn(s)) - W_hat^T Phi + m_hat g e3``;
- (3.3): ``D^a m_hat = +gamma_m s^T g e3``, no projection;
- (3.4): ``D^a W_hat = -gamma_w Phi s``.

The basis ``Phi`` is the same RBF basis as ftag's (the article gives none).
The signs of (3.3) and (3.4) do not cancel the Lyapunov cross terms (ftag.py).
"""

from __future__ import annotations

from .law import LawVariant

__all__ = ["PUBLISHED"]

PUBLISHED = LawVariant(
    name="published",
    leader_sign=-1,
    velocity_in_surface=False,
    adapt_mass=True,
    mass_sign=+1.0,
    mass_projection=False,
    use_nn=True,
    nn_sign=-1.0,
)
