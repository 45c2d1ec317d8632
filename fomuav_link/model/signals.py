"""Time signals of the plant: per-axis sums of sinusoids, vectorised over vehicles.

A vehicle's bias ``f_i(t)`` and disturbance ``d_i(t)`` are :class:`~fomuav_link.scenario.AxisSignal`
values: for each NEU axis a sum ``sum_m amp_m * fn_m(omega_m * t + phase_m)`` with ``fn`` ``sin``
or ``cos`` (an axis with no terms is 0). :class:`SinusoidSignal` evaluates one such signal per
vehicle at once: ``value(t) -> (n, 3)``.

Arithmetic, exactly (the FMU's C code repeats it):

- each distinct term ``fn(omega * t + phase)`` is computed once per call as a scalar with the C
  library's ``sin``/``cos`` (Python's ``math``), argument ``omega * t + phase`` (a product, then a
  sum: no fused multiply-add);
- each axis accumulates ``acc = acc + amp * term`` over its terms in the order the scenario lists
  them, starting from ``acc = 0.0``.

A vehicle evaluated alone (``n = 1``) or in a batch gives bit-identical numbers: the batch pads the
shorter term lists and skips the padding with ``where`` (not by adding zeros).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from ..scenario import AxisSignal

__all__ = ["SinusoidSignal"]

_FNS = {"sin": math.sin, "cos": math.cos}


class SinusoidSignal:
    """Per-vehicle vector signals: ``value(t)`` is ``(n, 3)`` in the signals' unit (N here), NEU.

    Args:
        signals: one :class:`AxisSignal` per vehicle (vehicles may differ).
    """

    def __init__(self, signals: Sequence[AxisSignal]):
        signals = tuple(signals)
        if not signals:
            raise ConfigError("signals: need at least one vehicle's AxisSignal")
        keys: dict[tuple[float, float, str], int] = {}
        n_slots = max(len(axis) for sig in signals for axis in sig.axes())
        n = len(signals)
        self._amp = np.zeros((n_slots, n, 3))
        self._key = np.zeros((n_slots, n, 3), dtype=np.intp)
        self._active = np.zeros((n_slots, n, 3), dtype=bool)
        for i, sig in enumerate(signals):
            if not isinstance(sig, AxisSignal):
                raise ConfigError(f"signals[{i}]: must be an AxisSignal, got {type(sig).__name__}")
            for axis, terms in enumerate(sig.axes()):
                for s, term in enumerate(terms):
                    if term.fn not in _FNS:
                        raise ConfigError(f"signals[{i}] axis {axis} term {s}: fn must be sin or cos, got {term.fn!r}")
                    key = (float(term.omega), float(term.phase), term.fn)
                    self._key[s, i, axis] = keys.setdefault(key, len(keys))
                    self._amp[s, i, axis] = term.amp
                    self._active[s, i, axis] = True
        # distinct terms in first-seen order (deterministic)
        self._terms = tuple(sorted(keys, key=keys.__getitem__))
        self._calls = tuple((_FNS[fn], omega, phase) for omega, phase, fn in self._terms)
        # slots where every vehicle and axis has a term: where(active, acc + x, acc) is acc + x
        self._full = tuple(bool(self._active[s].all()) for s in range(n_slots))
        self._n = n
        self._signals = signals

    @classmethod
    def stack(cls, *parts: SinusoidSignal) -> SinusoidSignal:
        """One signal over the vehicles of ``parts`` in order (``n = sum of their n``): rows
        ``[n_0 : n_0 + n_1]`` of its values are ``parts[1]``'s, bit for bit (each vehicle's sum
        is its own; one call evaluates the terms they share once)."""
        return cls([sig for part in parts for sig in part._signals])

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self._n

    @property
    def signals(self) -> tuple[AxisSignal, ...]:
        """The signal of each vehicle, as given."""
        return self._signals

    @property
    def n_terms(self) -> int:
        """Number of distinct ``fn(omega t + phase)`` terms evaluated per call."""
        return len(self._terms)

    def value(self, t: float) -> np.ndarray:
        """The signals at time ``t`` (s): ``(n, 3)`` float64."""
        t = float(t)
        terms = np.array([_FNS[fn](omega * t + phase) for omega, phase, fn in self._terms] or [0.0])
        acc = np.zeros((self._n, 3))
        for s in range(self._amp.shape[0]):
            acc = np.where(self._active[s], acc + self._amp[s] * terms[self._key[s]], acc)
        return acc

    def values(self, ts: Sequence[float]) -> np.ndarray:
        """The signals at several times: ``(len(ts), n, 3)``, each row bit-identical to ``value(t)``."""
        ts = [float(t) for t in ts]
        if not ts:
            return np.zeros((0, self._n, 3))
        if not self._terms:
            return np.zeros((len(ts), self._n, 3))
        calls = self._calls
        terms = np.array([fn(omega * t + phase) for t in ts for fn, omega, phase in calls]).reshape(len(ts), len(calls))
        acc = np.zeros((len(ts), self._n, 3))
        for s in range(self._amp.shape[0]):
            term = self._amp[s] * np.take(terms, self._key[s], axis=1)
            if self._full[s]:
                acc += term  # acc = acc + amp * term everywhere
            else:
                acc = np.where(self._active[s], acc + term, acc)
        return acc
