"""``ftag``: the corrected payload-adaptive containment controller (SPEC section 3).

Corrections to the printed law, each derived here:

1. **Leader term of e with a plus** (SPEC 3.1)::

       e_i = sum_j a_ij (x_i - x_j(t - tau)) + sum_k b_ik (x_i - x_k(t - tau))

   so ``e = 0`` at the containment target ``x*_F = -L1^{-1} L2 x_L``.

2. **Velocity in the surface** (SPEC 3.2). With ``d_i = sum_j a_ij + sum_k b_ik``
   and (delays aside) ``D^a e_i = ev_i``::

       D^a ev_i = d_i D^a v_i - (neighbours' D^a v) = (d_i / m_i) (u_i + d_i) - d_i g e3 - ...

   so ``s = ev + I^(1-a) e + l1 e + l2 sig(e)^rho`` has ``u`` in ``D^a s``
   (relative degree one); the printed surface has not.

3. **Signs of the adaptive laws.** Put ``m_tilde = m_hat - m`` and
   ``W_tilde = W_hat - W*``, with the lumped remainder scaled by ``m / d_i``
   approximated by ``W*^T Phi + eps``. With the control law
   ``u_c = -m_hat (k1 s + k2 sw(s)) - W_hat^T Phi + m_hat g e3`` (actuator ideal),
   ``(m / d_i) D^a s = -m_hat (k1 s + k2 sw) + m_tilde g e3 - W_tilde^T Phi + eps``.
   With ``V = (m / 2 d_i) s^T s + m_tilde^2 / (2 gamma_m) + tr(W_tilde^T W_tilde) / (2 gamma_w)``::

       D^a V <= s^T(-m_hat (k1 s + k2 sw) + eps)
                + m_tilde (g e3^T s + D^a m_hat / gamma_m)
                + tr(W_tilde^T (-Phi s^T + D^a W_hat / gamma_w))

   The cross terms vanish for ``D^a m_hat = -gamma_m g e3^T s`` and
   ``D^a W_hat = +gamma_w Phi s^T``: minus for the mass (the article prints
   plus), plus for the weights (the article prints minus). The mass estimate
   is projected onto ``[m_min, m_max]`` (Assumption 4.3). Physically: a vehicle
   too low has ``s_z < 0``, so ``m_hat`` grows and so does the hover term.

From the vertical channel alone ``m`` and the effectiveness ``g_i3`` enter
only as ``m / g_i3``, which is what ``m_hat`` converges to at hover (SPEC 3.5).
"""

from __future__ import annotations

from .law import LawVariant

__all__ = ["FTAG"]

FTAG = LawVariant(
    name="ftag",
    leader_sign=+1,
    velocity_in_surface=True,
    adapt_mass=True,
    mass_sign=-1.0,
    mass_projection=True,
    use_nn=True,
    nn_sign=+1.0,
)
