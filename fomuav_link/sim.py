"""The in-process reference simulator: plant, leaders, network and controllers in one loop.

Per control step ``k`` (``t_k = k dt``), vectorised over the followers::

    x_k, v_k   plant state (k = 0 from reset)
               --wire mavlink: what a controller reads (telemetry_roundtrip, float32)
    leaders    Leader.step(k): x_L(t_k), D^a x_L(t_k)
    ring       every agent's state stamped k (rows = global ids)
    samples    each follower's neighbours at t_k - tau, fixed neighbour order
               (network.slot_states: the one interpolation; before t = 0 the step-0 sample)
    e, ev      network.slot_containment_errors with the controller's leader sign
    u_c        controller.step(k, e, ev, x, v)
               --wire mavlink: what the vehicle gets (setpoint_roundtrip, the scenario's kind)
    plant      plant.step(u_c, k) -> x_{k+1}, v_{k+1}

This is, operation for operation, what the distributed run does (vehicle
processes, controller processes, zenoh), so the two can be compared to the
last bit (SPEC section 6). A run whose state becomes non-finite or leaves
``|x| <= 1e3 m`` ends with status ``diverged`` (the result holds the steps
done), never with an exception; a plant FMU that reports an error ends it
with status ``failed`` and the FMU's message. Series a plant does not give
(its ``absent`` attribute, e.g. a swapped FMU without applied-force outputs)
are NaN and named in ``RunResult.absent``.

Distances to the hull and the static targets are derived after the loop
(:func:`fomuav_link.network.network_series`), from the recorded states.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from .control import Controller, leaders_from_scenario, make_controller
from .errors import ConfigError, FMUError, NumericalError
from .kinds import SETPOINT_KINDS, WIRE_KINDS
from .model.plant import FractionalPlant, Plant
from .network import HistoryRing, Topology, build_slot_table, network_series, query_time, slot_containment_errors
from .results import RunResult, RunStatus
from .scenario import Scenario
from .timebase import delay_steps
from .transport.wire import setpoint_roundtrip, telemetry_roundtrip

__all__ = ["simulate", "DIVERGENCE_LIMIT", "WIRES"]

DIVERGENCE_LIMIT = 1e3  # m: a follower a kilometre out has left a ~10 m hull for good
WIRES = WIRE_KINDS

ProgressFn = Callable[[int, int], None]


class _SlotQuery:
    """``network.slot_states`` with one ``query_time`` call per distinct link delay instead of one
    per slot (same function, same ring lookup, so the same bits); when every delay is a whole
    number of steps, the samples ``k - lag`` themselves (``HistoryRing.at_steps``, equal to the
    interpolation at those times bit for bit)."""

    def __init__(self, table, dt: float):
        self.nf, self.width = table.sender.shape
        self.dt = dt
        self.senders = table.sender.reshape(-1)
        self.delays, inverse = np.unique(table.delay_s.reshape(-1), return_inverse=True)
        self.inverse = inverse.reshape(-1)
        lags = [delay_steps(float(d), dt) for d in self.delays]
        exact = all(d.exact for d in lags)
        self.lags = np.array([d.lag for d in lags], dtype=np.int64)[self.inverse] if exact else None

    def __call__(self, ring: HistoryRing, k: int) -> tuple[np.ndarray, np.ndarray]:
        if self.lags is not None:
            x, v = ring.at_steps(self.senders, k - self.lags)
        else:
            tq = np.array([query_time(k, self.dt, float(d)) for d in self.delays])[self.inverse]
            x, v = ring.at(self.senders, tq)
        return x.reshape(self.nf, self.width, 3), v.reshape(self.nf, self.width, 3)


def simulate(
    scenario: Scenario,
    *,
    plant: Plant | None = None,
    controller: Controller | None = None,
    wire: str = "none",
    progress: ProgressFn | None = None,
) -> RunResult:
    """Run ``scenario`` for ``clock.steps`` control steps.

    Args:
        scenario: what to run (controller kind, gains, clock, numerics from it).
        plant: a :class:`~fomuav_link.model.plant.Plant` of all followers (e.g. an FMU plant from
            ``fomuav_link.sitl.plants.make_plant``); default the scenario's FractionalPlant.
        controller: a :class:`~fomuav_link.control.Controller` serving all
            followers; default ``make_controller(scenario, nf)``.
        wire: ``none`` (float64 throughout) or ``mavlink`` (float32 rounding of telemetry and
            setpoints where the distributed run has it).
        progress: called as ``progress(k, steps)`` now and then.

    Returns:
        the :class:`RunResult`; ``info`` holds wall time and real-time factor.
    """
    if wire not in WIRES:
        raise ConfigError(f"wire: must be one of {WIRES}, got {wire!r}")
    kind = scenario.controller.setpoint
    if kind not in SETPOINT_KINDS:
        raise ConfigError(f"controller.setpoint: must be one of {SETPOINT_KINDS}, got {kind!r}")
    wall0 = time.perf_counter()
    topo = Topology.from_scenario(scenario)
    table = build_slot_table(topo)
    slot_states = _SlotQuery(table, scenario.clock.dt)
    nf, nl = topo.nf, topo.nl
    dt, steps = scenario.clock.dt, scenario.clock.steps
    if plant is None:
        plant = FractionalPlant.from_scenario(scenario)
    ctrl = make_controller(scenario, nf) if controller is None else controller
    leaders = leaders_from_scenario(scenario)
    ring = HistoryRing(dt, topo.max_delay + 2 * dt, nf + nl)
    vehicles = [scenario.vehicle_of(i) for i in scenario.follower_ids]
    m_u = np.array([v.m_u for v in vehicles])
    max_thrust = np.array([v.max_thrust for v in vehicles])
    g = scenario.model.g

    K1 = steps + 1
    x_rec = np.full((K1, nf, 3), np.nan)
    v_rec = np.full((K1, nf, 3), np.nan)
    e_rec = np.full((K1, nf, 3), np.nan)
    ev_rec = np.full((K1, nf, 3), np.nan)
    m_true = np.full((K1, nf), np.nan)
    xl_rec = np.full((K1, nl, 3), np.nan)
    vl_rec = np.full((K1, nl, 3), np.nan)
    s_rec = np.zeros((steps, nf, 3))
    mh_rec = np.zeros((steps, nf))
    nn_rec = np.zeros((steps, nf, 3))
    uc_rec = np.zeros((steps, nf, 3))
    ua_rec = np.zeros((steps, nf, 3))
    sat_rec = np.zeros((steps, nf, 3), dtype=bool)

    status, message = RunStatus.COMPLETED, ""
    every = max(1, steps // 200)
    out = plant.reset()
    ctrl.reset()
    last = 0  # last state index recorded
    k = 0
    try:
        for k in range(K1):
            x, v = np.asarray(out.x, dtype=np.float64), np.asarray(out.v, dtype=np.float64)
            x_rec[k], v_rec[k], m_true[k] = x, v, out.m_true
            last = k
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))) or np.max(np.abs(x)) > DIVERGENCE_LIMIT:
                status, message = (
                    RunStatus.DIVERGED,
                    f"state left |x| <= {DIVERGENCE_LIMIT:g} m or became non-finite at t = {k * dt:.3f} s",
                )
                break
            if wire == "mavlink":
                x, v = telemetry_roundtrip(x, v)
            lstates = [ld.step(k) for ld in leaders]
            xl = np.array([s.x for s in lstates])
            vl = np.array([s.v_alpha for s in lstates])
            xl_rec[k], vl_rec[k] = xl, vl
            ring.add(k, np.concatenate((x, xl)), np.concatenate((v, vl)))
            x_nb, v_nb = slot_states(ring, k)
            e, ev = slot_containment_errors(x, v, x_nb, v_nb, table, leader_sign=ctrl.leader_sign)
            e_rec[k], ev_rec[k] = e, ev
            if k == steps:
                break
            co = ctrl.step(k, e, ev, x, v)
            u = co.u_c
            if not np.all(np.isfinite(u)):
                status, message = RunStatus.DIVERGED, f"commanded force became non-finite at t = {k * dt:.3f} s"
                break
            if wire == "mavlink":
                u = setpoint_roundtrip(u, kind, m_u, g, max_thrust)
            s_rec[k], mh_rec[k], nn_rec[k], uc_rec[k] = co.s, co.m_hat, co.nn, co.u_c
            out = plant.step(u, k)
            ua_rec[k], sat_rec[k] = out.u_applied, out.saturated
            if progress is not None and k % every == 0:
                progress(k, steps)
    except NumericalError as exc:
        status, message = RunStatus.DIVERGED, f"at t = {k * dt:.3f} s: {exc}"
    except FMUError as exc:  # the plant FMU refused a step (its own message and log are in exc)
        status, message = RunStatus.FAILED, f"at step {k} (t = {k * dt:.3f} s): {exc}"
    except KeyboardInterrupt:
        status, message = RunStatus.INTERRUPTED, f"interrupted at t = {k * dt:.3f} s"
    if progress is not None:
        progress(steps if status is RunStatus.COMPLETED else k, steps)
    wall = time.perf_counter() - wall0

    n_states = last + 1
    n_ctrl = n_states - 1
    # leaders and errors at the diverged state may be missing: fill leaders from their trajectory
    if status is not RunStatus.COMPLETED and not np.all(np.isfinite(xl_rec[last])):
        from .control import trajectory_position

        xl_rec[last] = [trajectory_position(ld.trajectory, last * dt) for ld in scenario.leaders]
    sl = slice(0, n_states)
    series = network_series(scenario, x_rec[sl], xl_rec[sl])
    return RunResult(
        scenario=scenario,
        status=status,
        t=np.arange(n_states) * dt,
        x=x_rec[sl],
        v=v_rec[sl],
        e=e_rec[sl],
        ev=ev_rec[sl],
        hull_distance=series.hull_distance,
        target=series.target,
        m_true=m_true[sl],
        x_leaders=xl_rec[sl],
        v_leaders=vl_rec[sl],
        s=s_rec[:n_ctrl],
        m_hat=mh_rec[:n_ctrl],
        nn=nn_rec[:n_ctrl],
        u_c=uc_rec[:n_ctrl],
        u_applied=ua_rec[:n_ctrl],
        saturated=sat_rec[:n_ctrl],
        message=message,
        absent=tuple(getattr(plant, "absent", ())),
        info={
            "plant": type(plant).__name__,
            "wire": wire,
            "wall_time_s": wall,
            "real_time_factor": (n_ctrl * dt / wall) if wall > 0 else float("nan"),
        },
    )
