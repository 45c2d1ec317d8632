"""Simulated time as an integer step count: the one rule for "is this a whole number of steps?".

Time is ``t = k * dt`` everywhere (never a running sum). Durations, delays, the plant's internal
step and the wire's millisecond stamps must relate to ``dt`` by whole numbers, or the parts of a
distributed run would disagree on which sample a step means. The simulator, the controller
processes, the state bus (batch sizes), the scenario check and the emulator all decide it here,
with one tolerance: bit-identity and deadlock-freedom rest on them agreeing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "RATIO_REL_TOL",
    "whole_ratio",
    "DelaySteps",
    "delay_steps",
    "time_boot_ms",
    "step_of_time_boot_ms",
    "lockstep_dt_problem",
    "staggered",
]

RATIO_REL_TOL = 1e-9
"""``value / unit`` counts as the whole number ``m`` when ``|value/unit - m| <= RATIO_REL_TOL *
max(1, |value/unit|)`` (float quotients such as 0.08 / 0.01 = 7.999999999999999)."""


def whole_ratio(value: float, unit: float) -> int | None:
    """``m`` when ``value / unit`` is (within :data:`RATIO_REL_TOL`) the whole number ``m``, else None."""
    ratio = value / unit
    m = round(ratio)
    if abs(ratio - m) <= RATIO_REL_TOL * max(1.0, abs(ratio)):
        return int(m)
    return None


@dataclass(frozen=True)
class DelaySteps:
    """A delay measured in control steps.

    ``exact``: the delay is a whole number of steps, ``lag`` of them (a receiver at step ``k``
    reads the sender's sample ``k - lag`` itself). Otherwise ``lag = floor(delay / dt)``: the
    later of the two samples it interpolates between is ``k - lag``.
    """

    lag: int
    exact: bool


def delay_steps(delay_s: float, dt: float) -> DelaySteps:
    """``delay_s`` (s, >= 0) in steps of ``dt`` (s, > 0); see :class:`DelaySteps`."""
    m = whole_ratio(delay_s, dt)
    if m is not None:
        return DelaySteps(m, True)
    return DelaySteps(math.floor(delay_s / dt), False)


def staggered(k: int, phase: int, period: int) -> bool:
    """Whether step ``k`` is one of the every-``period``-steps steps of a sender with ``phase``:
    ``k = phase mod period`` (``period <= 0``: never). Senders that share a process or a receiver
    take different phases (their ids), so that their periodic work does not all fall in one step
    (in real time such a burst made the next step late)."""
    return period > 0 and k % period == phase % period


def time_boot_ms(k: int, dt: float) -> int:
    """The MAVLink ``time_boot_ms`` stamp of step ``k``: ``round(k * dt * 1000)`` ms (lockstep
    needs ``dt`` a whole number of ms so that stamps and steps map one to one)."""
    return int(round(k * dt * 1000.0))


def step_of_time_boot_ms(ms: int, dt: float) -> int:
    """The step whose stamp is ``ms`` (inverse of :func:`time_boot_ms`)."""
    return int(round(ms / (dt * 1000.0)))


def lockstep_dt_problem(dt: float) -> str | None:
    """Why ``dt`` cannot be the control step of a lockstep run, or None: lockstep matches a
    setpoint to its step by the wire's ``time_boot_ms``, so ``dt`` must be a whole number of ms."""
    if whole_ratio(dt, 1e-3) is None:
        return f"lockstep needs a whole number of milliseconds (MAVLink time_boot_ms), got {dt} s"
    return None
