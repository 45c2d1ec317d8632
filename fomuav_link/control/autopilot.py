"""The onboard autopilot's inner law: track a position / velocity / acceleration setpoint on the
fractional plant without knowing the payload (pure numerics; the flight modes are in ``sitl``).

Why this law. The vehicle is the plant of SPEC section 2 (``D^a x = v``, ``D^a v = (u + d)/m -
g e3``, faulty saturating actuator, unknown and changing payload). The article's own controller
is built for exactly that plant: the corrected adaptive sliding-mode law (``ftag``,
:mod:`fomuav_link.control.ftag`) with one leader and no neighbours *is* a single-vehicle tracking
law, and its mass adaptation is what lets it hover with a payload it does not know (``m_hat``
converges to ``m / g_3``, SPEC 3.5) and hold after a payload step. A PID would need an integrator
and gains tuned to the fractional order; this law has both built in and is already the one the
project validates. So the setpoint is the leader::

    p_ref   reference point, moved toward the setpoint (module docstring of Autopilot.step)
    e       = x - p_ref                        (m, NEU)
    ev      = v - D^a p_ref                    (m/s^a; D^a by the L1 scheme, online)
    u_c     = AdaptiveSlidingMode(FTAG without NN).step(k, e, ev, x, v).u_c + m_hat a_ff

The reference moves toward a position setpoint at most at the speed limits (m/s, horizontal and
up/down), integrates a velocity setpoint, and stays put otherwise: a step of 5 m becomes a ramp
the saturated actuator can follow. The switching term is the boundary layer ``sat(s / phi)`` by
default (no chattering of the thrust at hover). ``a_ff`` is the acceleration feed-forward
(m/s^2) of a setpoint that has one.

Shapes: one vehicle; vectors (3,) NEU. The law's internals are the ``n = 1`` case of the
vectorised controller (bit-identical whatever ``n``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConfigError
from ..fractional import CaputoDerivative
from ..scenario import ControllerSpec
from .ftag import FTAG
from .law import AdaptiveSlidingMode

__all__ = ["AutopilotLimits", "TrackingSetpoint", "AutopilotOutput", "Autopilot"]


@dataclass(frozen=True)
class AutopilotLimits:
    """Speed limits of the reference point, m/s: ``xy`` horizontal, ``up`` and ``down`` vertical."""

    xy: float = 2.0
    up: float = 1.0
    down: float = 0.7

    def check(self) -> None:
        for name in ("xy", "up", "down"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"autopilot.{name}_speed: must be > 0 m/s, got {value}")


@dataclass(frozen=True)
class TrackingSetpoint:
    """What to track, NEU, per axis (NaN = that component unused): ``position`` (3,) m,
    ``velocity`` (3,) m/s (physical dx/dt), ``acceleration`` (3,) m/s^2 (feed-forward). On an
    axis with a position the reference goes there (velocity ignored); with only a velocity it
    moves at that velocity; with neither it stays."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def hold(cls, position) -> TrackingSetpoint:
        """Hold ``position`` (3,) m."""
        nan = np.full(3, np.nan)
        return cls(np.array(position, dtype=float), nan, nan.copy())


@dataclass(frozen=True)
class AutopilotOutput:
    """One step: commanded force ``u_c`` (3,) N NEU, reference ``p_ref`` (3,) m, sliding
    variable ``s`` (3,), mass estimate ``m_hat`` kg."""

    u_c: np.ndarray
    p_ref: np.ndarray
    s: np.ndarray
    m_hat: float


class Autopilot:
    """Tracking law of one vehicle (see the module docstring).

    Args:
        spec: gains (``ControllerSpec``: lambda1, lambda2, rho, k1, k2, gamma_m, m_hat0, m_min,
            m_max, switching, phi; the NN is not used).
        alpha: fractional order; g: m/s^2; dt: control step, s.
        limits: speed limits of the reference.
        memory, tol, horizon: memory of the fractional operators inside.
    """

    def __init__(
        self,
        spec: ControllerSpec,
        *,
        alpha: float,
        g: float,
        dt: float,
        limits: AutopilotLimits = AutopilotLimits(),
        memory: str = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        limits.check()
        self.spec = replace(spec, nn=replace(spec.nn, enabled=False))
        self.alpha, self.g, self.dt = float(alpha), float(g), float(dt)
        self.limits = limits
        self._mem = {"memory": memory, "tol": tol, "horizon": horizon}
        self._law: AdaptiveSlidingMode | None = None
        self._deriv: CaputoDerivative | None = None
        self._parts: tuple[AdaptiveSlidingMode, CaputoDerivative] | None = None  # built once, reset on engage
        self._k = 0
        self.p_ref = np.zeros(3)

    @property
    def engaged(self) -> bool:
        """Whether :meth:`engage` was called since the last :meth:`disengage`."""
        return self._law is not None

    @property
    def m_hat(self) -> float:
        """The current mass estimate, kg (``m_hat0`` when not engaged)."""
        return float(self._law.m_hat[0]) if self._law is not None else float(self.spec.m_hat0)

    def engage(self, x) -> None:
        """Start tracking from position ``x`` (3,) m: fresh memories, reference at ``x``. (The
        operators are built once -- their SOE tables take tens of ms -- and reset here.)"""
        self.prepare()
        self._law, self._deriv = self._parts
        self._law.reset()
        self._deriv.reset()
        self._k = 0
        self.p_ref = np.array(x, dtype=float)

    def prepare(self) -> None:
        """Build the law's operators now (done by the first :meth:`engage` otherwise)."""
        if self._parts is None:
            law = AdaptiveSlidingMode(FTAG, self.spec, n=1, alpha=self.alpha, g=self.g, dt=self.dt, **self._mem)
            self._parts = (law, CaputoDerivative(self.alpha, self.dt, (3,), **self._mem))

    def disengage(self) -> None:
        """Stop (the next :meth:`engage` starts afresh)."""
        self._law = None
        self._deriv = None

    def set_gains(self, **gains: float) -> None:
        """Replace gains (``ControllerSpec`` field names); takes effect at the next :meth:`engage`."""
        self.spec = replace(self.spec, **gains)
        self._parts = None

    def _move_reference(self, sp: TrackingSetpoint) -> None:
        lim = self.limits
        dt = self.dt
        p = self.p_ref
        pos, vel = sp.position, sp.velocity
        step = np.zeros(3)
        for j in range(3):
            if math.isfinite(pos[j]):
                step[j] = pos[j] - p[j]
            elif math.isfinite(vel[j]):
                step[j] = vel[j] * dt
        # horizontal speed limit on the (x, y) step as a vector, vertical per direction
        h = math.hypot(step[0], step[1])
        if h > lim.xy * dt:
            step[:2] *= lim.xy * dt / h
        step[2] = min(max(step[2], -lim.down * dt), lim.up * dt)
        self.p_ref = p + step

    def step(self, x, v, setpoint: TrackingSetpoint) -> AutopilotOutput:
        """One control step from the measured position ``x`` (3,) m and a-order velocity ``v``
        (3,) m/s^a (the onboard estimate: the plant's state). Engages at ``x`` if needed."""
        x = np.asarray(x, dtype=float)
        v = np.asarray(v, dtype=float)
        if self._law is None:
            self.engage(x)
        self._move_reference(setpoint)
        v_ref = self._deriv.push(self.p_ref)
        e = (x - self.p_ref)[None, :]
        ev = (v - v_ref)[None, :]
        out = self._law.step(self._k, e, ev, x[None, :], v[None, :])
        self._k += 1
        u = out.u_c[0].copy()
        m_hat = float(out.m_hat[0])
        acc = setpoint.acceleration
        for j in range(3):
            if math.isfinite(acc[j]):
                u[j] += m_hat * acc[j]
        return AutopilotOutput(u_c=u, p_ref=self.p_ref.copy(), s=out.s[0].copy(), m_hat=m_hat)
