"""The fractional-order translational plant of SPEC section 2, vectorised over vehicles.

For follower ``i`` (NEU, z up)::

    D^a x_i = v_i
    D^a v_i = (u_i + d_i(t)) / m_i(t) - g e3          u_i = sat(G_i u_c,i + f_i(t))

(Caputo, ``0 < a <= 1``; ``v`` is the a-order velocity, dx/dt at a = 1). Written as Volterra equations
``v = v0 + I^a[acc]`` and ``x = x0 + I^a[v]`` with the Riemann-Liouville integral ``I^a``
(:class:`fomuav_link.fractional.RLIntegral`, product-integration trapezoid).

Discretisation, exactly (the FMU's C code replicates it bit for bit). Control step ``dt``, plant
step ``h = dt / substeps``; internal step ``j`` covers ``[t_j, t_{j+1}]`` with ``t_j = j * h``
computed as that product, ``j = k * substeps + i``. Over a control step ``u_c`` is held; for each
substep ``i = 0 .. substeps-1``::

    acc_start = (sat(G u_c + f(t_j))     + d(t_j))     / m(t_j)     - g e3
    acc_end   = (sat(G u_c + f(t_{j+1})) + d(t_{j+1})) / m(t_{j+1}) - g e3
    v_{j+1} = v0 + Iv.step(acc_start, acc_end)
    x_{j+1} = x0 + Ix.step(v_j, v_{j+1})

Both integrals are linear in their integrand on each substep, so this is the exact product-
integration trapezoid of the cascade (implicit in form, explicit because ``acc`` does not depend on
the state). ``m(t)`` at a payload step time is the new mass (``t >= t_step``). ``- g e3`` subtracts
``g`` from the z component only.

Every operation is elementwise over vehicles, so a vehicle simulated alone or in a batch of ``n``
gives bit-identical states.

Implementation (values unchanged, see ``tests/model/plant_reference.py``, the step-by-step
reference it is checked against bit for bit): ``u_c`` is validated once per control step; ``f``,
``d``, ``m`` and ``acc`` are evaluated for all ``substeps + 1`` times of the control step at once;
the two integrals run fused in one :class:`fomuav_link.fractional.RLCascade` (one stacked history,
``Ix``'s lagged sum formed only at the last substep, where ``x`` is output).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import ConfigError, NumericalError
from ..fractional import MemorySpec, RLCascade
from ..fractional._ckernel import MAX_PAYLOAD, MAX_TERMS, FkVehicle, kernel
from ..scenario import Scenario
from .actuator import Actuator
from .payload import PayloadSchedule
from .signals import SinusoidSignal

__all__ = ["Plant", "PlantParams", "PlantOutput", "FractionalPlant", "hover_force", "check_command", "LIVE_PARAMETERS"]

#: Plant parameters a running plant can change (:meth:`FractionalPlant.set_parameter`), with
#: whether they are per axis: ``payload`` kg (replaces the schedule from then on),
#: ``effectiveness`` (0, 1] (diagonal of G), ``bias_scale`` / ``disturbance_scale`` >= 0 (factors
#: on every amplitude of f(t) / d(t), per axis), ``lower`` / ``upper`` N (saturation bounds).
LIVE_PARAMETERS: dict[str, bool] = {
    "payload": False,
    "effectiveness": True,
    "bias_scale": True,
    "disturbance_scale": True,
    "lower": True,
    "upper": True,
}


@dataclass(frozen=True)
class PlantParams:
    """Vectorised parameters of ``n`` vehicles.

    Fields: ``vehicle_ids`` (n,) global ids; ``alpha`` fractional order; ``g`` m/s^2; ``m_u`` (n,)
    airframe mass kg; ``payload`` schedule; ``actuator`` (effectiveness, bias ``f``, saturation);
    ``disturbance`` ``d(t)`` N; ``x0`` (n, 3) m and ``v0`` (n, 3) m/s^a initial states, NEU.
    """

    vehicle_ids: tuple[int, ...]
    alpha: float
    g: float
    m_u: np.ndarray
    payload: PayloadSchedule
    actuator: Actuator
    disturbance: SinusoidSignal
    x0: np.ndarray
    v0: np.ndarray

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicle_ids)

    @classmethod
    def from_scenario(cls, scenario: Scenario, vehicle_ids: Sequence[int] | None = None) -> PlantParams:
        """Parameters of the followers ``vehicle_ids`` (global ids, in the given order; default:
        all followers) with their resolved vehicle specs and initial states."""
        ids = tuple(scenario.follower_ids if vehicle_ids is None else (int(i) for i in vehicle_ids))
        if not ids:
            raise ConfigError("vehicle_ids: need at least one follower id")
        if len(set(ids)) != len(ids):
            raise ConfigError(f"vehicle_ids: duplicates in {list(ids)}")
        followers = [scenario.follower(i) for i in ids]  # ScenarioError names an unknown id
        vehicles = [scenario.vehicle_of(i) for i in ids]
        m_u = np.array([v.m_u for v in vehicles])
        bias = SinusoidSignal([v.bias for v in vehicles])
        actuator = Actuator(
            effectiveness=np.array([v.effectiveness for v in vehicles]),
            bias=bias,
            lower=np.array([v.saturation.lower for v in vehicles]),
            upper=np.array([v.saturation.upper for v in vehicles]),
        )
        return cls(
            vehicle_ids=ids,
            alpha=scenario.model.alpha,
            g=scenario.model.g,
            m_u=m_u,
            payload=PayloadSchedule([v.payload for v in vehicles], m_u=m_u),
            actuator=actuator,
            disturbance=SinusoidSignal([v.disturbance for v in vehicles]),
            x0=np.array([f.x0 for f in followers], dtype=np.float64),
            v0=np.array([f.v0 for f in followers], dtype=np.float64),
        )


@dataclass(frozen=True)
class PlantOutput:
    """The plant at control step ``k`` (time ``t = k * dt`` s): position ``x`` (n, 3) m and a-order
    velocity ``v`` (n, 3) m/s^a, NEU; true total mass ``m_true`` (n,) kg at ``t``; the actuator's
    output ``u_applied`` (n, 3) N at the end of the last substep (zeros at ``k = 0``) and which
    axes were ``saturated`` (n, 3) bool."""

    k: int
    t: float
    x: np.ndarray
    v: np.ndarray
    m_true: np.ndarray
    u_applied: np.ndarray
    saturated: np.ndarray


class Plant(Protocol):
    """What the simulator and the emulator step: ``n`` vehicles at control step ``k``.

    :class:`FractionalPlant` (Python) and ``fomuav_link.fmu.plant.FMUPlant`` (any FMU with the
    plant's ports, through fmpy) provide it; ``fomuav_link.sitl.plants.make_plant`` picks one.
    A plant that holds resources also has ``close()``. Optional, for the SITL vehicles (the
    Python plant has them, the FMU plant not: its parameters are fixed at instantiation):
    ``set_parameter(row, name, value, axis)`` / ``parameter(row, name, axis)`` (live
    parameters, :data:`LIVE_PARAMETERS`) and ``restart(rows, x, v)`` (ground contact).
    """

    n: int

    def reset(self) -> PlantOutput:
        """Back to the initial state; the output at ``k = 0``."""

    def step(self, u_c: np.ndarray, k: int) -> PlantOutput:
        """Hold the commanded force ``u_c`` (n, 3) N NEU over control step ``k`` (all substeps);
        the output at ``k + 1``."""

    def get_state(self) -> Any:
        """A copy of the whole state (memory included), for :meth:`set_state`."""

    def set_state(self, state: Any) -> None:
        """Restore a state from :meth:`get_state` (bit-identical continuation)."""


def _all_finite(x: np.ndarray, v: np.ndarray) -> bool:
    """True iff x and v are finite: one dot product each (non-finite for NaN/Inf or |entry| >
    ~1e154; then the exact check decides)."""
    fx, fv = x.reshape(-1), v.reshape(-1)
    return math.isfinite(fx.dot(fx) + fv.dot(fv)) or bool(np.isfinite(fx).all() and np.isfinite(fv).all())


def hover_force(params: PlantParams, t: float | None = None) -> np.ndarray:
    """The failsafe's hover force ``m_u g e3`` (n, 3) N NEU for each vehicle's configured airframe
    mass (what its autopilot knows; the payload is unknown to it). ``t`` is accepted for call-site
    symmetry with the other time signals and does not change the result."""
    del t
    u = np.zeros((params.n, 3))
    u[:, 2] = params.m_u * params.g
    return u


def check_command(u_c: Any, k: Any, expected_k: int, vehicle_ids: Sequence[int]) -> np.ndarray:
    """The validation every plant applies to a command: ``k`` the integer step the plant is at,
    ``u_c`` a finite (n, 3) force in N NEU for ``n = len(vehicle_ids)``. Returns ``u_c`` as a
    float64 array; ConfigError for a wrong step, type or shape, NumericalError (naming the
    vehicles) for NaN/Inf."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise ConfigError(f"k: must be an integer control step, got {k!r}")
    if k != expected_k:
        raise ConfigError(f"k: the plant is at step {expected_k}, got a command for step {k}")
    try:
        u = np.asarray(u_c, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"u_c: must be a numeric (n, 3) array, got {type(u_c).__name__}") from None
    shape = (len(vehicle_ids), 3)
    if u.shape != shape:
        raise ConfigError(f"u_c: must have shape {shape} (n vehicles x 3, N NEU), got {u.shape}")
    if not np.isfinite(u).all():
        bad = ~np.all(np.isfinite(u), axis=1)
        ids = [vehicle_ids[r] for r in np.flatnonzero(bad)]
        raise NumericalError(f"u_c: non-finite commanded force for vehicle(s) {ids} at step {k}: {u[bad].tolist()}")
    return u


class _CPlant:
    """The plant's parameters as C ``FkVehicle`` records and the fixed buffers of ``fk_plant_acc``
    (the accelerations of a control step in the compiled kernel, same operations as the numpy
    code of :meth:`FractionalPlant.step`)."""

    def __init__(self, params: PlantParams, substeps: int):
        n = params.n
        self.vehicles = (FkVehicle * n)()
        act = params.actuator
        for r in range(n):
            v = self.vehicles[r]
            for a in range(3):
                v.eff[a], v.lower[a], v.upper[a] = act.effectiveness[r, a], act.lower[r, a], act.upper[r, a]
            v.m_u = params.m_u[r]
            for q, sig in enumerate((act.bias.signals[r], params.disturbance.signals[r])):
                for a, terms in enumerate(sig.axes()):
                    v.n_terms[q][a] = len(terms)
                    for t, term in enumerate(terms):
                        v.amp[q][a][t], v.omega[q][a][t], v.phase[q][a][t] = term.amp, term.omega, term.phase
                        v.is_cos[q][a][t] = term.fn == "cos"
            sched = params.payload.schedules[r]
            v.n_payload = len(sched)
            for b, bp in enumerate(sched):
                v.pay_t[b], v.pay_mass[b], v.pay_ramp[b] = bp.t, bp.mass, bp.ramp
        self.p_vehicles = ctypes.addressof(self.vehicles)
        self.uc = np.zeros((n, 3))
        self.acc = np.zeros((substeps + 1, n, 3))
        self.u = np.zeros((n, 3))
        self.sat = np.zeros((n, 3), dtype=np.int64)
        self.m = np.zeros(n)
        self.p_uc, self.p_acc = self.uc.ctypes.data, self.acc.ctypes.data
        self.p_u, self.p_sat, self.p_m = self.u.ctypes.data, self.sat.ctypes.data, self.m.ctypes.data

    @staticmethod
    def fits(params: PlantParams) -> bool:
        """Whether every vehicle fits the C record (terms per axis, payload breakpoints)."""
        sigs = params.actuator.bias.signals + params.disturbance.signals
        terms = max(len(axis) for sig in sigs for axis in sig.axes())
        return terms <= MAX_TERMS and max(len(s) for s in params.payload.schedules) <= MAX_PAYLOAD


class FractionalPlant:
    """The plant of ``params.n`` vehicles, stepped at the control rate.

    Args:
        params: vehicle parameters (:meth:`PlantParams.from_scenario`).
        dt: control step, s.
        substeps: plant steps per control step (integer >= 1).
        memory: history of the fractional integrals, ``"soe"`` (sum of exponentials), ``"full"``
            (exact, O(steps) a step) or a ``fractional.ShortMemory`` (biased; comparisons only).
        tol: SOE relative kernel error (``"soe"`` only).
        horizon: longest lag, s, with controlled SOE error (``"soe"`` only; the run's duration).
    """

    def __init__(
        self,
        params: PlantParams,
        dt: float,
        substeps: int = 1,
        memory: MemorySpec = "soe",
        tol: float = 1e-10,
        horizon: float = 3600.0,
    ):
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: must be a finite number > 0 s, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ConfigError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.params = params
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.memory = memory
        self.tol = tol
        self.horizon = horizon
        self._shape = (params.n, 3)
        self._signals = SinusoidSignal.stack(params.actuator.bias, params.disturbance)  # f and d in one call
        self._new_integrals()
        self._k = 0
        act = params.actuator
        self._live_defaults = (act.effectiveness.copy(), act.lower.copy(), act.upper.copy())
        self._clear_live()

    def _clear_live(self) -> None:
        n = self.params.n
        act = self.params.actuator
        eff, lower, upper = self._live_defaults
        act.effectiveness[...], act.lower[...], act.upper[...] = eff, lower, upper
        self._payload_override = np.full(n, np.nan)  # NaN: the schedule
        self._scale = np.ones((2 * n, 3))  # rows of f (bias) then d (disturbance)
        self._scaled = False
        self._c: _CPlant | bool | None = False  # the C record of the parameters: (re)built on the next step

    @classmethod
    def from_scenario(cls, scenario: Scenario, vehicle_ids: Sequence[int] | None = None) -> FractionalPlant:
        """The plant of the scenario's followers ``vehicle_ids`` (default: all) with its clock and numerics."""
        return cls(
            PlantParams.from_scenario(scenario, vehicle_ids),
            dt=scenario.clock.dt,
            substeps=scenario.clock.plant_substeps,
            memory=scenario.numerics.memory,
            tol=scenario.numerics.soe_tol,
            horizon=scenario.numerics.horizon(scenario.clock),
        )

    def _new_integrals(self) -> None:
        # v = v0 + I^a[acc] and x = x0 + I^a[v]: the two RL integrals, fused (fractional.RLCascade
        # computes exactly what two RLIntegral objects stepped as in the module docstring compute)
        self._cascade = RLCascade(
            self.params.alpha,
            self.h,
            self.params.v0,
            self.params.x0,
            memory=self.memory,
            tol=self.tol,
            horizon=self.horizon,
        )

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.params.n

    @property
    def k(self) -> int:
        """The control step the plant is at."""
        return self._k

    @property
    def n_exponentials(self) -> int:
        """Exponentials per fractional integral (0 for full memory)."""
        return int(self._cascade.n_exponentials)

    def reset(self) -> PlantOutput:
        """Back to the initial state; the output at ``k = 0``."""
        self._cascade.reset()
        self._k = 0
        self._clear_live()
        return PlantOutput(
            k=0,
            t=0.0,
            x=self.params.x0.copy(),
            v=self.params.v0.copy(),
            m_true=self.params.payload.total_mass(0.0),
            u_applied=np.zeros(self._shape),
            saturated=np.zeros(self._shape, dtype=bool),
        )

    def _check_command(self, u_c: Any, k: int) -> np.ndarray:
        return check_command(u_c, k, self._k, self.params.vehicle_ids)

    def step(self, u_c: np.ndarray, k: int) -> PlantOutput:
        """Advance from control step ``k`` to ``k + 1`` holding ``u_c`` (n, 3) N NEU."""
        u_c = self._check_command(u_c, k)  # the one validation of the step: the rest is finite
        p = self.params
        j0 = k * self.substeps
        if self._c is False:
            self._c = _CPlant(p, self.substeps) if kernel() is not None and _CPlant.fits(p) else None
        c = None if self._scaled or self._overridden else self._c  # live scales, payload: the numpy path
        if c is not None:  # the accelerations in C (fk_plant_acc: the operations below, same order)
            np.copyto(c.uc, u_c)
            kernel().plant_acc(
                c.p_vehicles, p.n, p.g, c.p_uc, j0, self.substeps, self.h, c.p_acc, c.p_u, c.p_sat, c.p_m
            )
            v, x = self._cascade.advance(c.acc)
            self._check_state(x, v, k)
            self._k = k + 1
            return PlantOutput(
                k=k + 1, t=(k + 1) * self.dt, x=x, v=v, m_true=c.m.copy(), u_applied=c.u.copy(), saturated=c.sat != 0
            )
        ts = [(j0 + i) * self.h for i in range(self.substeps + 1)]
        fd = self._signals.values(ts)  # (substeps + 1, 2n, 3): f(t) rows, then d(t) rows
        if self._scaled:
            fd = fd * self._scale
        n = p.n
        act = p.actuator.apply_with_bias(u_c, fd[:, :n])
        m = p.payload.total_mass_grid(ts)
        if self._overridden:
            m = np.where(np.isnan(self._payload_override), m, p.m_u + self._payload_override)
        acc = (act.u + fd[:, n:]) / m[..., None]  # (substeps + 1, n, 3), every substep end
        acc[..., 2] -= p.g
        v, x = self._cascade.advance(acc)  # the substeps of the module docstring, in order
        self._check_state(x, v, k)
        self._k = k + 1
        return PlantOutput(
            k=k + 1,
            t=(k + 1) * self.dt,
            x=x,
            v=v,
            m_true=m[-1].copy(),
            u_applied=act.u[-1].copy(),
            saturated=act.saturated[-1].copy(),
        )

    @property
    def _overridden(self) -> bool:
        return not bool(np.isnan(self._payload_override).all())

    def set_parameter(self, row: int, name: str, value: float, axis: int | None = None) -> None:
        """Change plant parameter ``name`` (:data:`LIVE_PARAMETERS`) of vehicle ``row`` (0..n-1)
        to ``value``; ``axis`` 0..2 for per-axis parameters. Takes effect from the next
        :meth:`step` (the step from the current ``k``), for every substep of it. ConfigError
        naming the argument when the name, row, axis or value is out of bounds (nothing changes)."""
        if name not in LIVE_PARAMETERS:
            raise ConfigError(f"name: not a live plant parameter: {name!r} (known: {sorted(LIVE_PARAMETERS)})")
        if not 0 <= int(row) < self.n:
            raise ConfigError(f"row: must be in 0..{self.n - 1}, got {row}")
        if LIVE_PARAMETERS[name] != (axis is not None) or (axis is not None and axis not in (0, 1, 2)):
            raise ConfigError(
                f"axis: {name} needs {'an axis 0..2' if LIVE_PARAMETERS[name] else 'no axis'}, got {axis!r}"
            )
        value = float(value)
        act = self.params.actuator
        if not math.isfinite(value):
            raise ConfigError(f"value: {name} must be finite, got {value}")
        self._c = False  # the C record of the parameters is rebuilt from the new values
        if name == "payload":
            if value < 0:
                raise ConfigError(f"value: payload must be >= 0 kg, got {value}")
            self._payload_override[row] = value
        elif name == "effectiveness":
            if not 0 < value <= 1:
                raise ConfigError(f"value: effectiveness must lie in (0, 1], got {value}")
            act.effectiveness[row, axis] = value
        elif name in ("bias_scale", "disturbance_scale"):
            if value < 0:
                raise ConfigError(f"value: {name} must be >= 0, got {value}")
            self._scale[row + (self.n if name == "disturbance_scale" else 0), axis] = value
            self._scaled = not bool(np.all(self._scale == 1.0))
        else:
            lower = value if name == "lower" else act.lower[row, axis]
            upper = value if name == "upper" else act.upper[row, axis]
            if not lower < upper:
                raise ConfigError(f"value: saturation needs lower < upper on axis {axis}, got {lower} >= {upper}")
            (act.lower if name == "lower" else act.upper)[row, axis] = value

    def parameter(self, row: int, name: str, axis: int | None = None) -> float:
        """The current value of live parameter ``name`` of vehicle ``row`` (see :meth:`set_parameter`)."""
        act = self.params.actuator
        if name == "payload":
            over = self._payload_override[row]
            if not math.isnan(over):
                return float(over)
            return float(self.params.payload.mass(self._k * self.dt)[row])
        if name == "effectiveness":
            return float(act.effectiveness[row, axis])
        if name in ("bias_scale", "disturbance_scale"):
            return float(self._scale[row + (self.n if name == "disturbance_scale" else 0), axis])
        if name in ("lower", "upper"):
            return float((act.lower if name == "lower" else act.upper)[row, axis])
        raise ConfigError(f"name: not a live plant parameter: {name!r} (known: {sorted(LIVE_PARAMETERS)})")

    def restart(self, rows, x: np.ndarray, v: np.ndarray) -> None:
        """Restart the motion of vehicles ``rows`` at the current step from position ``x`` (r, 3)
        m and a-order velocity ``v`` (r, 3) m/s^a: their fractional memory is forgotten (a
        Caputo process from a new initial time). Used for ground contact: a vehicle at rest on
        the ground has no memory of its flight. Other vehicles are untouched."""
        rows = np.asarray(rows, dtype=np.intp).reshape(-1)
        if rows.size == 0:
            return
        entries = (rows[:, None] * 3 + np.arange(3)[None, :]).reshape(-1)
        self._cascade.restart(entries, np.asarray(v, dtype=float).reshape(-1), np.asarray(x, dtype=float).reshape(-1))

    def _check_state(self, x: np.ndarray, v: np.ndarray, k: int) -> None:
        if not _all_finite(x, v):
            rows = np.flatnonzero(~(np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(v), axis=1)))
            raise NumericalError(
                f"plant state non-finite at step {k + 1} for vehicle(s) {[self.params.vehicle_ids[r] for r in rows]}"
            )

    def get_state(self) -> dict:
        """A snapshot (copies) from which :meth:`set_state` restores bit-identically: ``k``, ``x``,
        ``v`` and the states of the two integrals ``iv``, ``ix`` (``RLIntegral.get_state()`` format)."""
        iv, ix = self._cascade.integral_states()
        v0, x0 = self._cascade.initial_values
        return {"k": self._k, "x": self._cascade.z, "v": self._cascade.y, "iv": iv, "ix": ix, "x0": x0, "v0": v0}

    def set_state(self, state: dict) -> None:
        """Restore a snapshot taken by :meth:`get_state` of a plant with the same parameters."""
        try:
            k, x, v, iv, ix = (state[name] for name in ("k", "x", "v", "iv", "ix"))
        except (KeyError, TypeError):
            raise ConfigError("state: must be a dict from FractionalPlant.get_state() (keys k, x, v, iv, ix)") from None
        x = np.array(x, dtype=np.float64)
        v = np.array(v, dtype=np.float64)
        if x.shape != self._shape or v.shape != self._shape:
            raise ConfigError(f"state: x and v must have shape {self._shape}, got {x.shape}, {v.shape}")
        self._cascade.set_integral_states(iv, ix, v, x)
        if "x0" in state and "v0" in state:  # moved by restart()
            self._cascade.set_initial_values(state["v0"], state["x0"])
        self._k = int(k)
