"""The adaptive fractional-order sliding-mode containment law, in its variants.

For ``n`` followers, at control step ``k``::

    s    = [ev] + I^(1-a) e + l1 e + l2 sig(e)^rho              (surface.py)
    u_c  = -m_hat (k1 s + k2 sw(s)) - W_hat^T Phi(z) + m_hat g e3
    D^a m_hat = mass_sign * gamma_m * g * e3^T s    (projected onto [m_min, m_max] if asked)
    D^a W_hat = nn_sign * gamma_w * Phi(z) s^T      (W_hat (C, 3) per follower)

with ``sw`` the switching term (sign or boundary layer), ``Phi`` the Gaussian
RBF basis of rbf.py over ``z = [e, ev] / span``, and the adaptive laws held
over each step (adaptation.py). ``m_hat`` and ``W_hat`` used at step k are the
values reached at t_k; the rates computed from ``s_k`` move them to t_{k+1}.

What differs between ``ftag``, ``published`` and ``baseline`` is data: a
:class:`LawVariant` (ftag.py, published.py, baseline.py say why each sign is
what it is). All arithmetic is elementwise across followers. Where its three fractional
operators run on the C kernel, a step is one call of ``fk_law_step`` (control/_claw.py), to the
bit the numpy code below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, UsageError
from ..scenario import ControllerSpec
from ._claw import CLawStep
from .adaptation import FractionalAdaptiveLaw
from .base import ControlOutput
from .rbf import RBFBasis
from .surface import SlidingSurface, switch

__all__ = ["LawVariant", "AdaptiveSlidingMode"]


@dataclass(frozen=True)
class LawVariant:
    """Which terms and signs a controller uses.

    Attributes:
        name: ``ftag``, ``published`` or ``baseline``.
        leader_sign: sign of the leader term in e (+1 corrected, -1 as printed in (2.6)).
        velocity_in_surface: whether s leads with ev.
        adapt_mass: whether m_hat adapts (else fixed at m_hat0).
        mass_sign: sign of the mass law ``D^a m_hat = mass_sign gamma_m g e3^T s``.
        mass_projection: project m_hat onto [m_min, m_max].
        use_nn: whether the NN term and its law are on (also needs ``nn.enabled``).
        nn_sign: sign of the weight law ``D^a W_hat = nn_sign gamma_w Phi s^T``.
    """

    name: str
    leader_sign: int
    velocity_in_surface: bool
    adapt_mass: bool
    mass_sign: float
    mass_projection: bool
    use_nn: bool
    nn_sign: float


class AdaptiveSlidingMode:
    """The containment law of :class:`LawVariant` ``variant`` for ``n`` followers.

    Args:
        variant: the terms and signs.
        spec: gains (``ControllerSpec``: lambda1, lambda2, rho, k1, k2, gamma_m, gamma_w, m_hat0,
            m_min, m_max, switching, phi, nn).
        n: number of followers served (the arithmetic does not depend on it).
        alpha: fractional order a; g: gravity, m/s^2; dt: control step, s.
        memory, tol, horizon: memory of every fractional operator inside.
    """

    def __init__(
        self,
        variant: LawVariant,
        spec: ControllerSpec,
        *,
        n: int,
        alpha: float,
        g: float,
        dt: float,
        memory: str = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        if not isinstance(n, int) or n < 1:
            raise ConfigError(f"n: must be an integer >= 1, got {n!r}")
        self.variant, self.spec, self.n = variant, spec, n
        self.leader_sign = variant.leader_sign
        self.kind = variant.name
        self.g, self.dt = float(g), float(dt)
        mem = {"memory": memory, "tol": tol, "horizon": horizon}
        self.surface = SlidingSurface(
            alpha, dt, n, spec.lambda1, spec.lambda2, spec.rho, with_velocity=variant.velocity_in_surface, **mem
        )
        m0 = np.full(n, spec.m_hat0)
        if variant.adapt_mass:
            bounds = {"lower": spec.m_min, "upper": spec.m_max} if variant.mass_projection else {}
            self.mass: FractionalAdaptiveLaw | None = FractionalAdaptiveLaw(alpha, dt, m0, **bounds, **mem)
        else:
            self.mass = None
        self._m_fixed = m0
        self.nn_on = variant.use_nn and spec.nn.enabled
        if self.nn_on:
            self.basis: RBFBasis | None = RBFBasis(spec.nn.centres, spec.nn.width, spec.nn.span)
            self.weights: FractionalAdaptiveLaw | None = FractionalAdaptiveLaw(
                alpha, dt, np.zeros((n, 3, self.basis.size)), **mem
            )
        else:
            self.basis, self.weights = None, None
        self._zeros = np.zeros((n, 3))
        self._k = 0
        self._c: CLawStep | bool | None = None  # the C path, made at the first step (False: none)

    # ------------------------------------------------------------------ protocol

    def reset(self) -> None:
        self.surface.reset()
        if self.mass is not None:
            self.mass.reset()
        if self.weights is not None:
            self.weights.reset()
        self._k = 0

    @property
    def m_hat(self) -> np.ndarray:
        """Mass estimate for the next step, (n,) kg."""
        return self.mass.value if self.mass is not None else self._m_fixed

    @property
    def w_hat(self) -> np.ndarray | None:
        """NN weights W_hat, (n, C, 3) N (None when the NN is off)."""
        return None if self.weights is None else np.swapaxes(self.weights.value, 1, 2).copy()

    def step(self, k: int, e: np.ndarray, ev: np.ndarray, x: np.ndarray, v: np.ndarray) -> ControlOutput:
        """One control step (k = 0, 1, ... in order); see the module docstring for the law."""
        if k != self._k:
            raise UsageError(f"k: controller steps must come in order, expected {self._k}, got {k}")
        spec = self.spec
        m_hat = self.m_hat
        if self._c is None:
            self._c = CLawStep.make(self) or False
        fast = self._c.step(e, ev, m_hat) if self._c else None
        if fast is not None:  # the same step in the C kernel, one call (control/_claw.py)
            self._k = k + 1
            u, s, nn = fast
            return ControlOutput(u_c=u, s=s, m_hat=m_hat.copy(), nn=nn)
        s = self.surface.step(e, ev)
        mcol = m_hat[:, None]
        u = -mcol * (spec.k1 * s + spec.k2 * switch(s, spec.switching, spec.phi))
        if self.nn_on:
            phi = self.basis(e, ev)
            nn = RBFBasis.combine(self.weights.value, phi)
            u = u - nn
            self.weights.step((self.variant.nn_sign * spec.gamma_w) * RBFBasis.outer(s, phi))
        else:
            nn = self._zeros
        u[:, 2] += m_hat * self.g
        if self.mass is not None:
            self.mass.step((self.variant.mass_sign * spec.gamma_m * self.g) * s[:, 2])
        self._k = k + 1
        return ControlOutput(u_c=u, s=s, m_hat=m_hat.copy(), nn=nn.copy())

    def get_state(self) -> dict:
        state = {"k": self._k, "surface": self.surface.get_state()}
        if self.mass is not None:
            state["mass"] = self.mass.get_state()
        if self.weights is not None:
            state["weights"] = self.weights.get_state()
        return state

    def set_state(self, state: dict) -> None:
        self._k = int(state["k"])
        self.surface.set_state(state["surface"])
        if self.mass is not None:
            self.mass.set_state(state["mass"])
        if self.weights is not None:
            self.weights.set_state(state["weights"])
